"""GA checkpoints: every generation atomically, a log line each, and an exact resume.

A checkpoint may name only NumPy's array globals and the GA's own record classes (a crafted
file cannot run code); those classes' old paths, from before the package was split, are
mapped to their new ones, so that older runs still resume.
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
from pathlib import Path
from typing import Any

import numpy as np

from testbed._io import NUMPY_PICKLE_GLOBALS, atomic_pickle, load_pickle
from testbed.errors import CheckpointError
from testbed.training.ga.config import Evaluation, GAConfig, GAState, GenerationRecord

CHECKPOINT_NAME = "checkpoint.pkl"
"""File name of the checkpoint inside ``run_dir``."""
LOG_NAME = "log.jsonl"
"""File name of the per-generation JSON-lines log inside ``run_dir``."""

_CHECKPOINT_FORMAT = "testbed.ga.checkpoint"
_RECORDS = ("GAConfig", "Evaluation", "GenerationRecord")
_HERE = "testbed.training.ga.config"
# the globals a checkpoint may name (anything else is refused before it can run)
_CHECKPOINT_GLOBALS = NUMPY_PICKLE_GLOBALS | {(_HERE, name) for name in _RECORDS}
# where the record classes were before the subpackages (checkpoints written then still load)
_RENAMED = {("testbed.ga", name): (_HERE, name) for name in _RECORDS}
_CHECKPOINT_VERSION = 1
# Config fields that only decide when to stop, or how a generation is split into batches
# (results do not depend on it); they may change on resume (e.g. to extend a run).
_RESUME_FREE_FIELDS = frozenset({"generations", "stall_generations", "chunk_size"})


def checkpoint_payload(state: GAState, config: GAConfig, n_genes: int) -> dict[str, Any]:
    bit_generator = state.np_rng.bit_generator
    return {
        "format": _CHECKPOINT_FORMAT,
        "version": _CHECKPOINT_VERSION,
        "config": config,
        "n_genes": n_genes,
        "generation": state.generation,
        "population": state.genomes,
        "evaluations": list(state.evaluations),
        "best_genome": state.best_genome,
        "best_evaluation": state.best_evaluation,
        "stall": state.stall,
        "mutation_step": state.step,
        "random_state": state.random_state,
        "numpy_bit_generator": type(bit_generator).__name__,
        "numpy_state": bit_generator.state,
        "history": tuple(state.history),
        "total_evaluations": state.total_evaluations,
    }


def _check_state(state: GAState, config: GAConfig, n_genes: int) -> None:
    """Refuse a checkpoint whose values could not have been written by a run (ValueError)."""
    def genomes_ok(g: np.ndarray) -> bool:
        return bool(np.isfinite(g).all() and (g >= 0.0).all() and (g <= 1.0).all())

    if not genomes_ok(state.genomes):
        raise ValueError("population genes must be finite and in [0, 1]")
    if state.best_genome.shape != (n_genes,) or not genomes_ok(state.best_genome):
        raise ValueError(f"best genome must have {n_genes} genes in [0, 1]")
    if not all(isinstance(e, Evaluation) for e in (*state.evaluations, state.best_evaluation)):
        raise ValueError("evaluations must be Evaluation records")
    if not all(isinstance(r, GenerationRecord) for r in state.history):
        raise ValueError("history must hold GenerationRecord entries")
    if min(state.generation, state.stall, state.total_evaluations) < 0:
        raise ValueError("generation, stall and total evaluations must be >= 0")
    if not config.min_step <= state.step <= config.max_step:
        raise ValueError(f"mutation step {state.step} is outside [{config.min_step}, "
                         f"{config.max_step}]")
    try:
        random.Random().setstate(state.random_state)
    except (TypeError, ValueError, IndexError):
        raise ValueError("the random-number state is malformed") from None


def load_checkpoint(path: Path, config: GAConfig, n_genes: int) -> GAState:
    payload = load_pickle(path, _CHECKPOINT_GLOBALS, _RENAMED)
    if not isinstance(payload, dict) or payload.get("format") != _CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a GA checkpoint")
    if payload.get("version") != _CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint version {payload.get('version')!r}, "
            f"expected {_CHECKPOINT_VERSION}"
        )
    try:
        stored: GAConfig = payload["config"]
        if payload["n_genes"] != n_genes:
            raise CheckpointError(
                f"checkpoint {path} is for {payload['n_genes']!r} genes, not {n_genes}"
            )
        differences = [
            f"{f.name} ({getattr(stored, f.name)!r} != {getattr(config, f.name)!r})"
            for f in dataclasses.fields(GAConfig)
            if f.name not in _RESUME_FREE_FIELDS
            and getattr(stored, f.name) != getattr(config, f.name)
        ]
        if differences:
            raise CheckpointError(
                f"checkpoint {path} was written with a different config: " + ", ".join(differences)
            )
        kind = getattr(np.random, str(payload["numpy_bit_generator"]), None)
        if not (isinstance(kind, type) and issubclass(kind, np.random.BitGenerator)):
            raise ValueError(f"unknown bit generator {payload['numpy_bit_generator']!r}")
        bit_generator = kind()
        bit_generator.state = payload["numpy_state"]
        genomes = np.array(payload["population"], dtype=float)
        evaluations = list(payload["evaluations"])
        if genomes.shape != (config.population, n_genes) or len(evaluations) != len(genomes):
            raise CheckpointError(f"checkpoint {path} holds a population of the wrong shape")
        state = GAState(
            generation=int(payload["generation"]),
            genomes=genomes,
            evaluations=evaluations,
            best_genome=np.array(payload["best_genome"], dtype=float),
            best_evaluation=payload["best_evaluation"],
            stall=int(payload["stall"]),
            step=float(payload["mutation_step"]),
            random_state=payload["random_state"],
            np_rng=np.random.Generator(bit_generator),
            history=list(payload["history"]),
            total_evaluations=int(payload["total_evaluations"]),
        )
        _check_state(state, config, n_genes)
        return state
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"corrupt checkpoint {path}: {type(exc).__name__}: {exc}") from None


def log_line(record: GenerationRecord) -> str:
    return json.dumps(record.to_json_dict(), sort_keys=True) + "\n"


def _append_log(path: Path, record: GenerationRecord) -> None:
    with open(path, "a", encoding="utf-8") as handle:
        handle.write(log_line(record))
        handle.flush()
        os.fsync(handle.fileno())


def save(run_dir: Path | None, state: GAState, config: GAConfig, n_genes: int) -> None:
    """Checkpoint, then log: a kill in between is repaired on resume (log rewritten)."""
    if run_dir is None:
        return
    atomic_pickle(run_dir / CHECKPOINT_NAME, checkpoint_payload(state, config, n_genes))
    _append_log(run_dir / LOG_NAME, state.history[-1])
