"""``clearance train``: SB3 PPO / SAC on the testbed, with frozen checkpoints and resume.

Layout of ``--out`` (the zoo)::

    manifest.json            every run's settings and every checkpoint with its hashes
    ppo-1M/policy.{json,npz} the exported numpy policy (what validation loads)
    ppo-1M.zip               the SB3 zip of that checkpoint (no replay buffer)
    .runs/ppo/latest.zip     a recent snapshot for resuming mid-interval (not committed)
    .runs/sac/latest_replay_buffer.pkl

A run killed at any point resumes from the newest of its snapshot and its last
checkpoint with the step count it had (SB3's ``num_timesteps``); SAC reloads its replay
buffer when the snapshot has one (a resume from a committed checkpoint alone starts with
an empty buffer, which the manifest records).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance.errors import InvalidInputError, RuntimeFailure, expected
from clearance.rollout.seeds import MAX_INDEX, TRAINING_STREAM
from clearance.train.manifest import (
    checkpoint_dir,
    checkpoint_name,
    library_versions,
    note,
    read_manifest,
    run_of,
    write_manifest,
)
from clearance.train.objectives import Multipliers, ShapingParameters, SpecShaping, check_objective
from clearance.train.progress import progress_display

if TYPE_CHECKING:
    from clearance.conditions import ConditionDistribution
    from clearance.domains.base import Domain
    from clearance.safety import SafetySpec
    from clearance.train.env import TestbedEnv

RUN_PREFIX = {"spec": "safe", "lagrangian": "lagrangian"}

#: PPO: the well-known LunarLanderContinuous settings (RL Baselines3 Zoo).
PPO_HYPERPARAMETERS: dict[str, Any] = {
    "n_steps": 1024, "batch_size": 64, "gae_lambda": 0.98, "gamma": 0.999, "n_epochs": 4, "ent_coef": 0.01,
    "learning_rate": 3e-4, "policy": "MlpPolicy", "net_arch": [64, 64], "activation": "tanh",
}
#: SAC: chosen to reach 2M steps in the compute here (measured ~684 steps/s with 4 envs and
#: [64, 64] networks): 4 envs, one gradient step per vector step → update-to-data ratio 1/4.
SAC_HYPERPARAMETERS: dict[str, Any] = {
    "learning_rate": 7.3e-4, "buffer_size": 1_000_000, "batch_size": 256, "gamma": 0.99, "tau": 0.01,
    "train_freq": 1, "gradient_steps": 1, "learning_starts": 10_000, "ent_coef": "auto",
    "policy": "MlpPolicy", "net_arch": [64, 64], "activation": "relu",
}
DEFAULT_N_ENVS = {"ppo": 16, "sac": 4}
HYPERPARAMETERS = {"ppo": PPO_HYPERPARAMETERS, "sac": SAC_HYPERPARAMETERS}


@dataclass
class TrainConfig:
    algo: str
    timesteps: int
    checkpoint_every: int
    conditions: str
    seed: int
    out: Path
    n_envs: int | None = None
    resume: bool = False
    threads: int = 1
    snapshot_every: int = 250_000
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    objective: str = "reward"
    shaping: ShapingParameters = field(default_factory=ShapingParameters)
    #: A built-in controller of the domain to behaviour-clone (with DAgger) before RL.
    warm_start: str | None = None
    #: Overrides of the warm start's fields (``WarmStart``), e.g. action_std.
    warm_start_options: dict[str, Any] = field(default_factory=dict)
    #: The run's name (manifest key and checkpoint prefix); default from the objective.
    run_name: str | None = None

    def __post_init__(self) -> None:
        if self.algo not in HYPERPARAMETERS:
            raise InvalidInputError(expected(f"an algorithm among {sorted(HYPERPARAMETERS)}", self.algo))
        if self.checkpoint_every > self.timesteps:
            raise InvalidInputError(expected(f"a checkpoint interval ≤ the run's {self.timesteps} steps",
                                             self.checkpoint_every))
        if self.seed < 0:
            raise InvalidInputError(expected("a seed ≥ 0", self.seed))
        self.n_envs = self.n_envs or DEFAULT_N_ENVS[self.algo]
        if self.n_envs < 1:
            raise InvalidInputError(expected("n-envs ≥ 1", self.n_envs))
        unknown = sorted(set(self.hyperparameters) - set(HYPERPARAMETERS[self.algo]))
        if unknown:
            raise InvalidInputError(expected(f"{self.algo} hyperparameters among {sorted(HYPERPARAMETERS[self.algo])}",
                                             unknown[0]))
        self.hyperparameters = {**HYPERPARAMETERS[self.algo], **self.hyperparameters}
        self.out = Path(self.out)
        check_objective(self.objective)
        # Potential-based shaping keeps the optimal policies only with the algorithm's own γ.
        self.shaping = replace(self.shaping, gamma=float(self.hyperparameters["gamma"]))

    @property
    def run(self) -> str:
        """The run's key in the manifest and its checkpoints' prefix: ``ppo`` for the reward
        zoo, ``safe-ppo`` / ``lagrangian-ppo`` for the safety-aware ones."""
        if self.run_name:
            return self.run_name
        return self.algo if self.objective == "reward" else f"{RUN_PREFIX[self.objective]}-{self.algo}"

    def settings(self) -> dict[str, Any]:
        """What must match for a resume (timesteps may grow)."""
        settings = {"algo": self.algo, "checkpoint_every": self.checkpoint_every, "conditions": self.conditions,
                    "seed": self.seed, "n_envs": self.n_envs, "hyperparameters": self.hyperparameters}
        if self.objective != "reward":  # the reward zoo's manifest stays as it was written
            settings["objective"] = self.objective
            settings["shaping"] = self.shaping.describe()
        if self.warm_start:
            settings["warm_start"] = self.warm_start
            if self.warm_start_options:
                settings["warm_start_options"] = self.warm_start_options
        return settings


def check_out_dir(cfg: TrainConfig, manifest: dict[str, Any]) -> dict[str, Any] | None:
    """The existing run of this algorithm, if resuming; refuse anything that would overwrite."""
    run = manifest["runs"].get(cfg.run)
    if run is None:
        if cfg.resume:
            raise InvalidInputError(expected(f"a {cfg.run} run in {cfg.out} to resume", "none"))
        clash = [p for p in cfg.out.glob(f"{cfg.run}-*") if p.exists()]
        if clash:
            raise InvalidInputError(expected(f"an output directory without {cfg.run} checkpoints of another run",
                                             str(clash[0])))
        return None
    if not cfg.resume:
        raise InvalidInputError(expected(f"--resume to continue the {cfg.run} run in {cfg.out} (or another --out)",
                                         "an existing run"))
    for key, want in cfg.settings().items():
        have = run["settings"].get(key)
        if json.dumps(have, sort_keys=True) != json.dumps(want, sort_keys=True):
            raise InvalidInputError(expected(f"the same {key} as the {cfg.run} run being resumed ({have!r})", want))
    return run


def train(cfg: TrainConfig, show_progress: bool = True, validator: Any = None) -> dict[str, Any]:
    """Train (or resume) the run ``cfg`` describes, freezing a checkpoint every ``checkpoint_every`` steps.

    Args:
        cfg: the run.
        show_progress: a progress bar (TTY) or a line every 30 s on stderr.
        validator: an SB3 callback with ``checkpoint_verdict()`` (``clearance train
            --validate-rollouts`` passes ``clearance.integrations.sb3.ClearanceCallback``): it runs
            inside ``learn`` and each checkpoint's verdict goes into the manifest.

    Returns:
        The manifest, as written to ``cfg.out / "manifest.json"``.
    """
    cfg.out.mkdir(parents=True, exist_ok=True)
    manifest = read_manifest(cfg.out)
    existing = check_out_dir(cfg, manifest)

    import torch

    torch.set_num_threads(cfg.threads)
    from clearance.domains import get_domain, load_conditions

    domain = get_domain("lunar-lander")
    conditions = load_conditions(domain, cfg.conditions)
    spec = domain.default_spec()
    run_dir = cfg.out / ".runs" / cfg.run
    run_dir.mkdir(parents=True, exist_ok=True)
    multipliers = _multipliers(cfg, spec, existing, run_dir)
    vec, model, resumed = _model(cfg, existing, run_dir, domain, conditions, spec, multipliers, manifest)
    run = existing or {"settings": cfg.settings(), "notes": [], "wall_seconds": 0.0}
    if not resumed and cfg.warm_start:
        run["warm_start"] = _warm_start(cfg, model, domain, conditions, spec)
    run["settings"] = cfg.settings()
    run["timesteps"] = cfg.timesteps
    run["seed_stream"] = (f"training environments draw from SeedSequence(seed, spawn_key=({TRAINING_STREAM}, rank, "
                          f"resume_step)); validation rollout i uses spawn_key=(i,), i ≤ {MAX_INDEX}: disjoint")
    manifest["runs"][cfg.run] = run
    write_manifest(cfg.out, manifest, cfg.run)
    try:
        _learn_in_segments(cfg, model, manifest, run, run_dir, _Tracker(multipliers), validator, show_progress)
    finally:
        vec.close()
    return manifest


def _model(cfg: TrainConfig, existing: dict[str, Any] | None, run_dir: Path, domain: Domain,
           conditions: ConditionDistribution, spec: SafetySpec, multipliers: Multipliers | None,
           manifest: dict[str, Any]) -> tuple[Any, Any, bool]:
    """The training envs and the model: resumed from the newest snapshot or checkpoint of the
    run (SAC with its replay buffer when the snapshot has one), else new."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    from clearance.train.env import TestbedEnv

    start_from, start_steps, buffer_path = _resume_point(cfg, existing, run_dir)

    def shaping() -> SpecShaping | None:
        return None if cfg.objective == "reward" else SpecShaping(spec, cfg.shaping, multipliers)

    # One process: the envs share the multipliers object.
    fns = [lambda r=r: TestbedEnv(domain, conditions, spec, cfg.seed, r, start_steps, shaping())
           for r in range(int(cfg.n_envs or DEFAULT_N_ENVS[cfg.algo]))]
    vec = DummyVecEnv(fns)  # type: ignore[arg-type]  # default-argument lambdas: callables of no argument
    algo_cls = PPO if cfg.algo == "ppo" else SAC
    if start_from is None:
        return vec, _new_model(algo_cls, cfg, dict(cfg.hyperparameters), vec), False
    model = algo_cls.load(str(start_from), env=vec, device="cpu")
    if cfg.algo == "sac":
        if buffer_path is not None and buffer_path.exists():
            model.load_replay_buffer(str(buffer_path))  # type: ignore[union-attr]  # SAC here
        else:
            note(manifest, cfg.run, f"resumed at {model.num_timesteps} steps with an empty replay buffer")
    return vec, model, True


def _learn_in_segments(cfg: TrainConfig, model: Any, manifest: dict[str, Any], run: dict[str, Any], run_dir: Path,
                       tracker: _Tracker, validator: Any, show_progress: bool) -> None:
    """``model.learn`` up to each checkpoint in turn; freeze it, validate it (``validator``),
    write the manifest."""
    callback = _make_callback(tracker, cfg, run_dir, model)
    if validator is not None:
        from stable_baselines3.common.callbacks import CallbackList

        callback = CallbackList([callback, validator])
    t0 = time.perf_counter()
    every = cfg.checkpoint_every
    with progress_display(show_progress, cfg) as bar:
        task = bar.add_task(cfg.run, total=cfg.timesteps, completed=model.num_timesteps, info="")
        tracker.on_update = lambda steps: bar.update(task, completed=min(steps, cfg.timesteps),
                                                     info=tracker.describe())
        while model.num_timesteps < cfg.timesteps:
            target = min((model.num_timesteps // every + 1) * every, cfg.timesteps)
            seg_t0, seg_steps = time.perf_counter(), model.num_timesteps
            model.learn(total_timesteps=target - model.num_timesteps, reset_num_timesteps=False,
                        callback=callback, progress_bar=False)
            fps = (model.num_timesteps - seg_steps) / max(time.perf_counter() - seg_t0, 1e-9)
            if not (model.num_timesteps >= target and (target % every == 0 or target == cfg.timesteps)):
                continue
            entry = _save_checkpoint(cfg, model, target, tracker, fps, manifest)
            if validator is not None:
                entry["validation"] = validator.checkpoint_verdict()
            run["wall_seconds"] = run.get("wall_seconds", 0.0) + (time.perf_counter() - t0)
            t0 = time.perf_counter()
            write_manifest(cfg.out, manifest, cfg.run)
            bar.console.print(f"checkpoint {entry['name']} at {entry['timesteps']} steps "
                              f"(reward {entry['training_reward']}, safe {entry['training_safe_rate']})"
                              + _validation_text(entry.get("validation")))


def _validation_text(v: dict[str, Any] | None) -> str:
    if v is None:
        return ""
    return f"; validation {v['decision']} S {v['successes']}/{v['trials']}, q {v['approval_probability']:.4f}"


def _critic_warmup_steps(cfg: TrainConfig) -> int:
    from clearance.train.warmstart import WarmStart

    return int(cfg.warm_start_options.get("critic_warmup_steps", WarmStart("").critic_warmup_steps))


def _warm_start(cfg: TrainConfig, model: Any, domain: Domain, conditions: ConditionDistribution, spec: SafetySpec
                ) -> dict[str, Any]:
    from clearance.train.env import TestbedEnv
    from clearance.train.warmstart import WarmStart, behaviour_clone

    builtins = domain.builtin_controllers()
    demonstrator = cfg.warm_start
    if demonstrator is None or demonstrator not in builtins:
        raise InvalidInputError(expected(f"a warm-start controller among {sorted(builtins)}", demonstrator))
    if cfg.algo != "ppo":
        raise InvalidInputError(expected("--warm-start with --algo ppo", cfg.algo))

    def make_env(rank: int) -> TestbedEnv:
        return TestbedEnv(domain, conditions, spec, cfg.seed, rank)

    from clearance.train.warmstart import set_actor_trainable

    known = WarmStart(demonstrator).describe()
    unknown = sorted(set(cfg.warm_start_options) - set(known) - {"demonstrator"})
    if unknown:
        raise InvalidInputError(expected(f"a warm-start option among {sorted(set(known) - {'demonstrator'})}",
                                         unknown[0]))
    ws = WarmStart(**{**known, **cfg.warm_start_options})
    record = behaviour_clone(model, make_env, builtins[demonstrator](), ws,
                             log=lambda m: print(m, file=sys.stderr, flush=True))
    set_actor_trainable(model.policy, False)  # released by the callback after the critic warm-up
    return record


def _resume_point(cfg: TrainConfig, existing: dict[str, Any] | None, run_dir: Path
                  ) -> tuple[Path | None, int, Path | None]:
    if existing is None:
        return None, 0, None
    candidates: list[tuple[int, Path, Path | None]] = []
    latest = run_dir / "latest.zip"
    state = run_dir / "latest.json"
    if latest.exists() and state.exists():
        try:
            steps = int(json.loads(state.read_text())["num_timesteps"])
            candidates.append((steps, latest, run_dir / "latest_replay_buffer.pkl"))
        except (ValueError, KeyError, json.JSONDecodeError):
            pass
    for ck in existing.get("checkpoints", []):
        zip_path = cfg.out / ck["zip"]
        if zip_path.exists():
            candidates.append((int(ck["timesteps"]), zip_path, None))
    if not candidates:
        raise RuntimeFailure(expected(f"a checkpoint or snapshot of the {cfg.run} run to resume from", "none"))
    steps, path, buf = max(candidates, key=lambda c: c[0])
    return path, steps, buf


def _new_model(algo_cls: Any, cfg: TrainConfig, hp: dict[str, Any], vec: Any) -> Any:
    import torch

    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hp.pop("activation")]
    net_arch = hp.pop("net_arch")
    policy = hp.pop("policy")
    return algo_cls(policy, vec, seed=cfg.seed, device="cpu", verbose=0,
                    policy_kwargs={"net_arch": net_arch, "activation_fn": act}, **hp)


def _multipliers(cfg: TrainConfig, spec: SafetySpec, existing: dict[str, Any] | None, run_dir: Path
                 ) -> Multipliers | None:
    """The Lagrange multipliers of a lagrangian run, restored from the newest snapshot on resume."""
    if cfg.objective != "lagrangian":
        return None
    multipliers = Multipliers(spec, cfg.shaping)
    saved: dict[str, float] = {}
    if existing is not None:
        state = run_dir / "latest.json"
        ckpts = existing.get("checkpoints", [])
        candidates = [(int(c["timesteps"]), c.get("multipliers") or {}) for c in ckpts]
        if state.exists():
            try:
                data = json.loads(state.read_text())
                candidates.append((int(data["num_timesteps"]), data.get("multipliers") or {}))
            except (ValueError, KeyError, json.JSONDecodeError):
                pass
        if candidates:
            saved = max(candidates, key=lambda c: c[0])[1]
    for name, value in saved.items():
        if name in multipliers.values:
            multipliers.values[name] = float(value)
    return multipliers


def _objective_fields(cfg: TrainConfig, tracker: _Tracker) -> dict[str, Any]:
    if cfg.objective == "reward":
        return {}
    fields: dict[str, Any] = {"objective": cfg.objective, "shaping": cfg.shaping.describe()}
    if tracker.multipliers is not None:
        fields["multipliers"] = tracker.multipliers.describe()
    return fields


class _Tracker:
    def __init__(self, multipliers: Multipliers | None = None) -> None:
        self.multipliers = multipliers
        self.rewards: deque[float] = deque(maxlen=100)
        self.safe: deque[bool] = deque(maxlen=100)
        self.t0 = time.perf_counter()
        self.steps0: int | None = None
        self.steps = 0
        self.on_update = lambda steps: None

    def fps(self) -> float:
        if self.steps0 is None:
            return 0.0
        return (self.steps - self.steps0) / max(time.perf_counter() - self.t0, 1e-9)

    def mean_reward(self) -> float | None:
        return round(sum(self.rewards) / len(self.rewards), 1) if self.rewards else None

    def safe_rate(self) -> float | None:
        return round(sum(self.safe) / len(self.safe), 3) if self.safe else None

    def describe(self) -> str:
        text = f"{self.fps():.0f} steps/s  reward {self.mean_reward()}  safe {self.safe_rate()}"
        if self.multipliers is not None:
            text += "  λ " + " ".join(f"{k}={v:.2f}" for k, v in self.multipliers.values.items())
        return text


def _make_callback(tracker: _Tracker, cfg: TrainConfig, run_dir: Path, model: Any) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Callback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self._last_snapshot = model.num_timesteps
            self._last_update = 0.0

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    tracker.rewards.append(float(info["episode"]["r"]))
                    tracker.safe.append(bool(info.get("safe", False)))
            n = self.model.num_timesteps
            if tracker.steps0 is None:
                tracker.steps0, tracker.t0 = n, time.perf_counter()
            tracker.steps = n
            now = time.perf_counter()
            if now - self._last_update > 0.5:
                self._last_update = now
                tracker.on_update(n)
            if n - self._last_snapshot >= cfg.snapshot_every:
                self._last_snapshot = n
                _snapshot(self.model, run_dir, cfg.algo, tracker.multipliers)
            return True

        def _on_rollout_end(self) -> None:
            if tracker.multipliers is not None:
                tracker.multipliers.update()
            if cfg.warm_start and self.model.num_timesteps >= _critic_warmup_steps(cfg):
                from clearance.train.warmstart import set_actor_trainable

                set_actor_trainable(self.model.policy, True)

    return Callback()


def _snapshot(model: Any, run_dir: Path, algo: str, multipliers: Multipliers | None = None) -> None:
    # Write then rename: a kill mid-write leaves the previous snapshot intact.
    tmp = run_dir / "latest.tmp.zip"
    model.save(str(tmp))
    if algo == "sac":
        buf_tmp = run_dir / "latest_replay_buffer.tmp.pkl"
        model.save_replay_buffer(str(buf_tmp))
        os.replace(buf_tmp, run_dir / "latest_replay_buffer.pkl")
    os.replace(tmp, run_dir / "latest.zip")
    state: dict[str, Any] = {"num_timesteps": int(model.num_timesteps)}
    if multipliers is not None:
        state["multipliers"] = multipliers.describe()
    (run_dir / "latest.json").write_text(json.dumps(state))


def _save_checkpoint(cfg: TrainConfig, model: Any, nominal: int, tracker: _Tracker, fps: float,
                     manifest: dict[str, Any]) -> dict[str, Any]:
    from clearance.policies.base import sha256_file
    from clearance.policies.mlp import exported_files
    from clearance.policies.sb3 import read_sb3_zip

    name = checkpoint_name(cfg.run, nominal)
    dname = checkpoint_dir(cfg.run, nominal)
    zip_path = cfg.out / f"{dname}.zip"
    tmp = cfg.out / f".{dname}.tmp.zip"
    model.save(str(tmp))
    os.replace(tmp, zip_path)
    policy = read_sb3_zip(zip_path, name=name)
    policy.save(cfg.out / dname)
    files = [zip_path, *exported_files(cfg.out / dname)]
    entry = {
        "name": name,
        "algo": cfg.algo,
        "dir": dname,
        "zip": zip_path.name,
        "timesteps": int(model.num_timesteps),
        "nominal_timesteps": nominal,
        "seed": cfg.seed,
        "conditions": cfg.conditions,
        "n_envs": cfg.n_envs,
        "hyperparameters": cfg.hyperparameters,
        "update_to_data_ratio": (cfg.hyperparameters["gradient_steps"] / (cfg.hyperparameters["train_freq"] * cfg.n_envs)
                                 if cfg.algo == "sac" else None),
        "fps": round(fps, 1),
        "training_reward": tracker.mean_reward(),
        "training_safe_rate": tracker.safe_rate(),
        **_objective_fields(cfg, tracker),
        "saved_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "sha256": {str(f.relative_to(cfg.out)): sha256_file(f) for f in files},
        "versions": library_versions(),
    }
    run = manifest["runs"][cfg.run]
    run.setdefault("checkpoints", [])
    run["checkpoints"] = [c for c in run["checkpoints"] if c["name"] != name] + [entry]
    manifest["controllers"] = [c for c in manifest.get("controllers", []) if c["name"] != name] + [
        {"name": name, "dir": dname, "algo": cfg.algo, "run": cfg.run, "timesteps": entry["timesteps"]}]
    manifest["controllers"].sort(key=lambda c: (run_of(c), c["timesteps"]))
    return entry
