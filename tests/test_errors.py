"""tdbs.errors: every exit code a command returns is one of EXIT_CODES, each run status has
one."""

from tdbs import errors
from tdbs.results import FINISHED, RAN_TO_END, STATUSES, STOPPED_EARLY


def test_each_run_status_has_a_documented_exit_code():
    assert set(errors.STATUS_EXIT) == set(STATUSES)
    assert all(code in errors.EXIT_CODES for code in errors.STATUS_EXIT.values())
    assert errors.status_exit("ok") == 0 and errors.status_exit("singular") == 10
    assert errors.status_exit("no such status") == errors.EXIT_INTERNAL == 1


def test_the_named_exit_codes_are_documented():
    named = [v for k, v in vars(errors).items() if k.startswith("EXIT_") and isinstance(v, int)]
    assert len(named) >= 6 and all(code in errors.EXIT_CODES for code in named)


def test_the_status_groups_split_the_statuses():
    assert set(FINISHED) == set(RAN_TO_END) | set(STOPPED_EARLY)
    assert set(STATUSES) == set(FINISHED) | {"interrupted"}
    assert not set(RAN_TO_END) & set(STOPPED_EARLY)
