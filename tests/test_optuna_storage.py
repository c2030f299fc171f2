"""An Optuna study stored in sqlite resumes (``hydra.sweeper.storage=sqlite:///...``).

hydra-optuna-sweeper caps optuna < 3 (2.10.1); its sqlite storage needs SQLAlchemy 1.4 (the cluster extra
pins < 2). With SQLAlchemy 2.x the first ``create_study(storage=...)`` raises AssertionError.
"""

from __future__ import annotations

import pytest

optuna = pytest.importorskip("optuna")


def test_sqlite_study_resumes_where_it_stopped(tmp_path):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    url = f"sqlite:///{tmp_path / 'search.db'}"

    def objective(trial):
        return (trial.suggest_float("x", -2.0, 2.0) - 0.5) ** 2

    first = optuna.create_study(
        storage=url, study_name="s", load_if_exists=True, sampler=optuna.samplers.RandomSampler(seed=0)
    )
    first.optimize(objective, n_trials=3)
    seen = [t.params["x"] for t in first.trials]
    del first
    again = optuna.create_study(
        storage=url, study_name="s", load_if_exists=True, sampler=optuna.samplers.RandomSampler(seed=1)
    )
    assert [t.params["x"] for t in again.trials] == seen  # the stored trials came back
    again.optimize(objective, n_trials=2)
    assert len(again.trials) == 5 and [t.number for t in again.trials] == [0, 1, 2, 3, 4]
    assert again.best_value == min((x - 0.5) ** 2 for x in [t.params["x"] for t in again.trials])
