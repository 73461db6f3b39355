"""``clearance._imports.optional_import``: an optional extra missing is a one-line refusal."""

import pytest

from clearance._imports import optional_import
from clearance.errors import ControllerLoadError, InvalidInputError


def test_returns_the_top_level_package():
    import json

    assert optional_import("json.decoder", "reading JSON", None) is json


def test_a_missing_module_names_the_need_and_the_extra():
    with pytest.raises(InvalidInputError) as err:
        optional_import("no_such_module_xyz.sub", "a .parquet export", "parquet")
    message = str(err.value)
    assert message == ("expected no_such_module_xyz installed for a .parquet export (pip install 'clearance[parquet]'), "
                       "got 'no module no_such_module_xyz'")
    assert "\n" not in message


def test_the_error_class_is_the_callers():
    with pytest.raises(ControllerLoadError, match="an ONNX controller"):
        optional_import("no_such_module_xyz", "an ONNX controller", None, ControllerLoadError)
