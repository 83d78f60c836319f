"""tdbs.progress: the one bar, over a run's steps or a study's cases."""

import io

import tdbs.progress as progress


class _Bar:
    def __init__(self, **kw):
        self.kw, self.n, self.closed, self.postfix = kw, 0, False, None

    def update(self, k):
        self.n += k

    def refresh(self):
        pass

    def set_postfix_str(self, text, refresh=True):
        self.postfix = text

    def close(self):
        self.closed = True


def test_cases_advance_one_at_a_time_and_steps_set_the_position(monkeypatch):
    import tqdm

    made = []
    monkeypatch.setattr(tqdm, "tqdm", lambda **kw: made.append(_Bar(**kw)) or made[-1])
    update, close = progress.progress_bar(3, "sweep")
    update("case-a")
    update("case-b")
    close()
    assert made[0].n == 2 and made[0].postfix == "case-b" and made[0].closed
    assert made[0].kw["total"] == 3 and made[0].kw["leave"]
    update, close = progress.progress_bar(None, "elbow", unit="step")
    assert len(made) == 1                      # a run's bar waits for its total
    update(5, 100)
    update(40, 100)
    close()
    assert made[1].n == 40 and made[1].kw["total"] == 100 and not made[1].kw["leave"]


def test_the_bar_is_off_when_standard_error_is_not_a_terminal(monkeypatch):
    err = io.StringIO()                        # not a terminal: tqdm's disable=None
    monkeypatch.setattr("sys.stderr", err)
    update, close = progress.progress_bar(2, "x")
    update("a")
    close()
    assert err.getvalue() == ""
