"""The Optuna side of a study: the import and the samplers."""

from __future__ import annotations

import hashlib
import warnings

from ..errors import ConfigError
from .study import Study


def import_optuna():
    """Optuna, or a one-line ConfigError saying how to install it."""
    try:
        import optuna
    except ImportError:  # pragma: no cover - the tune extra is missing
        raise ConfigError(
            "tune",
            "optuna is not installed",
            "install the tune extra: pip install 'epuck-swarm[tune]'",
        ) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def sampler_seed(study_seed: int, k: int) -> int:
    """The seed of trial k's sampler (32 bits of SHA-256 of the study seed and k)."""
    digest = hashlib.sha256(f"epuck-swarm/tune-sampler/v1|{study_seed}|{k}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


def make_sampler(study: Study, k: int):
    """Trial k's sampler: TPE (default), CMA-ES or random, seeded from the study and k."""
    optuna = import_optuna()
    seed = sampler_seed(study.seed, k)
    if study.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if study.sampler == "cmaes":  # categorical keys are drawn at random (CMA-ES is numeric)
        return optuna.samplers.CmaEsSampler(
            seed=seed, n_startup_trials=study.startup_trials, warn_independent_sampling=False
        )
    return optuna.samplers.TPESampler(
        seed=seed, n_startup_trials=study.startup_trials, multivariate=True, constant_liar=True
    )
