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


def test_a_long_quoted_value_is_cut_and_the_message_stays_one_line():
    from tdbs.errors import QUOTE_KEPT, RobotModelError

    name = "9" * 5000
    error = RobotModelError(f"material '{name}' has no color", file="arm.urdf",
                            key="k" * 300, hint=f'define "{name}" under <robot>')
    text = str(error)
    assert len(text) < 400 and "\n" not in text
    assert f"material '{'9' * QUOTE_KEPT}…' has no color" in text
    assert f'define "{"9" * QUOTE_KEPT}…" under' in text
    assert error.key == "k" * QUOTE_KEPT + "…"
    short = RobotModelError("joint 'shoulder' has no <limit>", joint="shoulder")
    assert str(short) == "joint 'shoulder': joint 'shoulder' has no <limit>"
    # prose's apostrophes are not quotes, and a quoted path stays whole
    path = "/" + "deep/" * 40 + "arm.urdf"
    prose = f"link 'arm' names '{path}', outside the robot's folder (" + "x" * 100 + "'s)"
    assert RobotModelError(prose).message == prose
