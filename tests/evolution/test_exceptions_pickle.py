"""Errors cross process pools: they must survive pickling with their fields."""

from __future__ import annotations

import pickle

from db.exceptions import IllegalTransition, LeaseLost
from evolution.exceptions import ProgramSyntaxError, SyncSpecError


def test_domain_errors_round_trip_through_pickle() -> None:
    errors = [
        ProgramSyntaxError("unknown function 'exp'", line=2, column=14),
        SyncSpecError("bad phase", column=4),
        LeaseLost(3, "coordinator-a"),
        IllegalTransition(1, "running", "delete"),
    ]
    for error in errors:
        copy = pickle.loads(pickle.dumps(error))
        assert type(copy) is type(error)
        assert str(copy) == str(error)
        assert vars(copy) == vars(error)
