"""FISs as JSON-friendly dicts (the controller file's ``fis`` entries), and back."""

from __future__ import annotations

from typing import Any

import numpy as np

from testbed.control.fis.evaluate import MamdaniFIS
from testbed.control.fis.structure import FISParams, FISStructure, Variable

__all__ = ["fis_from_dict", "fis_to_dict"]


def _variable_dict(var: Variable) -> dict[str, Any]:
    return {"name": var.name, "lo": var.lo, "hi": var.hi, "terms": list(var.terms)}


def fis_to_dict(fis: MamdaniFIS) -> dict[str, Any]:
    """JSON-friendly dict (plain lists of floats and ints).

    Args:
        fis: The FIS.

    Returns:
        Keys ``inputs``, ``outputs``, ``antecedents``, ``input_mfs``, ``output_mfs``,
        ``consequents``, ``weights``.
    """
    st, p = fis.structure, fis.params
    return {
        "inputs": [_variable_dict(v) for v in st.inputs],
        "outputs": [_variable_dict(v) for v in st.outputs],
        "antecedents": st.antecedents.tolist(),
        "input_mfs": p.input_mfs[0].tolist(),
        "output_mfs": p.output_mfs[0].tolist(),
        "consequents": p.consequents[0].tolist(),
        "weights": p.weights[0].tolist(),
    }


_DICT_KEYS = (
    "inputs",
    "outputs",
    "antecedents",
    "input_mfs",
    "output_mfs",
    "consequents",
    "weights",
)


def _variable_from(key: str, i: int, d: Any) -> Variable:
    try:
        return Variable(d["name"], d["lo"], d["hi"], tuple(d["terms"]))
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"bad {key}[{i}]: {err!r}") from None


def _array_from(key: str, value: Any, dtype) -> np.ndarray:
    try:
        arr = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise ValueError(f"bad {key}: {err}") from None
    if dtype is int and not np.array_equal(arr, np.array(value, dtype=float)):
        raise ValueError(f"bad {key}: expected integers")
    return arr


def fis_from_dict(d: dict[str, Any]) -> MamdaniFIS:
    """Inverse of :func:`fis_to_dict`.

    Args:
        d: The dict.

    Returns:
        The FIS.

    Raises:
        ValueError: Naming the missing or bad key.
    """
    if not isinstance(d, dict):
        raise ValueError(f"expected a dict, got {type(d).__name__}")
    missing = [k for k in _DICT_KEYS if k not in d]
    if missing:
        raise ValueError(f"missing key {missing[0]!r}")
    inputs = tuple(_variable_from("inputs", i, v) for i, v in enumerate(d["inputs"]))
    outputs = tuple(_variable_from("outputs", i, v) for i, v in enumerate(d["outputs"]))
    arrays = {
        k: _array_from(k, d[k], float if "mfs" in k or k == "weights" else int)
        for k in _DICT_KEYS[2:]
    }
    try:
        structure = FISStructure(inputs, outputs, arrays["antecedents"])
    except ValueError as err:
        raise ValueError(f"bad antecedents/inputs/outputs: {err}") from None
    try:
        params = FISParams.single(
            arrays["input_mfs"], arrays["output_mfs"], arrays["consequents"], arrays["weights"]
        )
        return MamdaniFIS(structure, params)
    except ValueError as err:
        raise ValueError(f"bad parameter keys: {err}") from None
