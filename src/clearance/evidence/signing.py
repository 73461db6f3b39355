"""Ed25519 keys and DSSE envelopes: what a signed verdict is made of (``clearance keygen``,
``attest``, ``verify``).

The ledger key (``keys.py``) is a shared secret: it makes a chain that only its holder can
extend, and only its holder can check. A verdict that travels with a model must be checkable by
someone who holds no secret, so it is signed with an Ed25519 private key and checked with the
public key. The private key lives beside the ledger key (``~/.config/clearance/signing-key``,
mode 0600, ``$CLEARANCE_SIGNING_KEY`` to name another), is hidden from user code by the box as
the ledger key is, and never enters a ledger, an attestation or a log.

The envelope is DSSE (Dead Simple Signing Envelope, v1, as in-toto and Sigstore use it): the
signature covers ``PAE(payloadType, payload)`` = ``"DSSEv1" SP len(type) SP type SP len(body) SP
body`` (lengths in ASCII decimal bytes), so neither the type nor the body can be swapped.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clearance._box import SIGNING_KEY_ENV, signing_key_path
from clearance.errors import InvalidInputError, VerificationFailed, expected

__all__ = ["PAYLOAD_TYPE", "SigningKey", "VerifyKey", "generate_keys", "open_envelope", "pae", "seal_envelope",
           "signing_key_path"]

PAYLOAD_TYPE = "application/vnd.in-toto+json"


# cryptography (a dependency) is imported where a key is used: a CLI start need not pay for it.
def _ed25519() -> Any:
    from cryptography.hazmat.primitives.asymmetric import ed25519

    return ed25519


def _serialization() -> Any:
    from cryptography.hazmat.primitives import serialization

    return serialization


def pae(payload_type: str, payload: bytes) -> bytes:
    """DSSE's pre-authentication encoding of (type, body)."""
    kind = payload_type.encode()
    return b"DSSEv1 %d %s %d %s" % (len(kind), kind, len(payload), payload)


def key_id(public_raw: bytes) -> str:
    """A public key's id: SHA-256 of its 32 raw bytes (what ``keyid`` names in an envelope)."""
    return "SHA256:" + hashlib.sha256(public_raw).hexdigest()


@dataclass(frozen=True)
class VerifyKey:
    raw: bytes

    @property
    def id(self) -> str:
        return key_id(self.raw)

    @classmethod
    def read(cls, path: str | Path) -> VerifyKey:
        """A public key from its PEM file (``clearance keygen`` writes ``signing-key.pub``)."""
        ser = _serialization()
        ed = _ed25519()
        text = _read(Path(path), "an Ed25519 public key file (PEM)")
        try:
            key = ser.load_pem_public_key(text)
        except (ValueError, TypeError):
            raise InvalidInputError(expected("an Ed25519 public key file (PEM)", str(path))) from None
        if not isinstance(key, ed.Ed25519PublicKey):
            raise InvalidInputError(expected("an Ed25519 public key", f"{path} ({type(key).__name__})"))
        return cls(key.public_bytes(ser.Encoding.Raw, ser.PublicFormat.Raw))

    def verifies(self, message: bytes, signature: bytes) -> bool:
        from cryptography.exceptions import InvalidSignature

        try:
            _ed25519().Ed25519PublicKey.from_public_bytes(self.raw).verify(signature, message)
        except InvalidSignature:
            return False
        return True


class SigningKey:
    """A private key, read from its file (refused when others may read it, as ssh does)."""

    def __init__(self, key: Any) -> None:
        self._key = key
        ser = _serialization()
        self.verify_key = VerifyKey(key.public_key().public_bytes(ser.Encoding.Raw, ser.PublicFormat.Raw))

    @classmethod
    def read(cls, path: str | Path | None = None) -> SigningKey:
        path = Path(path) if path is not None else signing_key_path()
        if not path.is_file():
            raise InvalidInputError(expected(f"a signing key file (clearance keygen writes one; {SIGNING_KEY_ENV} or "
                                          "--key names another)", str(path)))
        if path.stat().st_mode & 0o077:
            raise InvalidInputError(expected(f"a signing key readable only by its owner (chmod 600 {path})",
                                          f"mode {oct(path.stat().st_mode & 0o777)}"))
        text = _read(path, "an Ed25519 private key file (PEM)")
        try:
            key = _serialization().load_pem_private_key(text, password=None)
        except (ValueError, TypeError):
            raise InvalidInputError(expected("an unencrypted Ed25519 private key file (PEM)", str(path))) from None
        if not isinstance(key, _ed25519().Ed25519PrivateKey):
            raise InvalidInputError(expected("an Ed25519 private key", f"{path} ({type(key).__name__})"))
        return cls(key)

    def sign(self, message: bytes) -> bytes:
        return bytes(self._key.sign(message))


def _read(path: Path, what: str) -> bytes:
    try:
        if path.stat().st_size > 64 * 1024 or not path.is_file():
            raise InvalidInputError(expected(what, str(path)))
        return path.read_bytes()
    except OSError as exc:
        raise InvalidInputError(expected(what, f"{path} ({exc.strerror})")) from None


def generate_keys(path: Path, *, force: bool = False) -> tuple[Path, Path]:
    """A new Ed25519 key pair: the private key at ``path`` (0600, created exclusively unless
    ``force``), the public key at ``path.pub``."""
    ser = _serialization()
    public = path.with_name(path.name + ".pub")
    if not force:
        for p in (path, public):
            if p.exists():
                raise InvalidInputError(expected("a key path that does not exist yet (or --force: the old key is lost)",
                                                 str(p)))
    key = _ed25519().Ed25519PrivateKey.generate()
    private_pem = key.private_bytes(ser.Encoding.PEM, ser.PrivateFormat.PKCS8, ser.NoEncryption())
    public_pem = key.public_key().public_bytes(ser.Encoding.PEM, ser.PublicFormat.SubjectPublicKeyInfo)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(private_pem)
    os.replace(tmp, path)
    public.write_bytes(public_pem)
    return path, public


def seal_envelope(statement: dict[str, Any], key: SigningKey) -> dict[str, Any]:
    """The DSSE envelope of ``statement`` (canonical JSON), signed with ``key``."""
    body = json.dumps(statement, sort_keys=True, separators=(",", ":")).encode()
    signature = key.sign(pae(PAYLOAD_TYPE, body))
    return {"payloadType": PAYLOAD_TYPE, "payload": base64.b64encode(body).decode(),
            "signatures": [{"keyid": key.verify_key.id, "sig": base64.b64encode(signature).decode()}]}


def open_envelope(envelope: Any, key: VerifyKey) -> dict[str, Any]:
    """The statement inside ``envelope`` if one of its signatures is ``key``'s over exactly its
    type and payload; ``VerificationFailed`` otherwise."""
    if not isinstance(envelope, dict) or not isinstance(envelope.get("signatures"), list):
        raise VerificationFailed(expected("a DSSE envelope (payloadType, payload, signatures)", type(envelope).__name__))
    kind, payload = envelope.get("payloadType"), envelope.get("payload")
    if kind != PAYLOAD_TYPE or not isinstance(payload, str):
        raise VerificationFailed(expected(f"a DSSE envelope of {PAYLOAD_TYPE}", str(kind)[:80]))
    try:
        body = base64.b64decode(payload, validate=True)
        signatures = [base64.b64decode(s["sig"], validate=True) for s in envelope["signatures"]
                      if isinstance(s, dict) and isinstance(s.get("sig"), str)]
    except (binascii.Error, ValueError):
        raise VerificationFailed(expected("base64 payload and signatures", "text that does not decode")) from None
    if not any(key.verifies(pae(kind, body), sig) for sig in signatures):
        raise VerificationFailed(expected(f"a signature by the key {key.id[:23]}… over this attestation",
                                      "none that verifies (changed, or signed with another key)"))
    try:
        statement = json.loads(body)
    except ValueError:
        raise VerificationFailed(expected("a JSON statement in the envelope", "a payload that is not JSON")) from None
    if not isinstance(statement, dict):
        raise VerificationFailed(expected("an in-toto statement (a JSON object)", type(statement).__name__))
    return statement
