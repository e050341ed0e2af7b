"""Editor jobs (issue 18, item 1): in order, cancellable, with a time budget; a stuck job never blocks the next one."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import pytest

from smartshapes.editor.document import Document
from smartshapes.editor.jobs import JobRunner, protected
from smartshapes.errors import BadInput, EditorError


def _spin(stop: threading.Event | None = None, seconds: float = 600.0) -> None:
    """A pure-Python busy loop (like brushing thousands of dabs)."""
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end and not (stop and stop.is_set()):
        x += 1


@pytest.fixture
def runner():
    events = {"errors": [], "cancelled": [], "busy": []}
    r = JobRunner(
        30.0, on_error=lambda e, j: events["errors"].append(e), on_cancel=lambda j: events["cancelled"].append(j), on_busy=events["busy"].append
    )
    r.events = events
    yield r
    r.stop()


def test_jobs_run_in_order_and_errors_are_reported_not_raised(runner):
    seen = []
    for i in range(20):
        runner.submit(seen.append, i)
    runner.submit(lambda: (_ for _ in ()).throw(BadInput("bad value")))
    assert runner.call(lambda: 7) == 7
    assert seen == list(range(20))
    assert [str(e) for e in runner.events["errors"]] == ["bad value"]
    with pytest.raises(BadInput, match="bad value"):  # call() raises instead
        runner.call(lambda: (_ for _ in ()).throw(BadInput("bad value")))


def test_an_urgent_job_stops_a_running_one_and_answers_at_once(runner):
    started = threading.Event()

    def stuck():
        started.set()
        _spin()

    runner.submit(stuck, label="brush")
    runner.submit(lambda: "never", label="queued behind it")
    assert started.wait(10)
    t0 = time.monotonic()
    assert runner.call(lambda: "undo", urgent=True, label="Undo") == "undo"
    assert time.monotonic() - t0 < 2.0
    (job,) = runner.events["cancelled"]
    assert job.label == "brush" and "Undo" in job.reason
    assert runner.call(lambda: "still working") == "still working"


def test_the_time_budget_stops_a_job_and_the_runner_goes_on():
    cancelled = []
    r = JobRunner(0.5, on_cancel=cancelled.append)
    try:
        t0 = time.monotonic()
        r.submit(_spin, label="endless")
        assert r.call(lambda: "next", timeout=10) == "next"
        assert 0.4 < time.monotonic() - t0 < 5.0
        assert cancelled and "budget" in cancelled[0].reason
    finally:
        r.stop()


def test_a_cancelled_job_cannot_change_a_document_even_if_it_keeps_running(runner):
    doc = Document(0)
    go_on, started = threading.Event(), threading.Event()

    def slow_edit():
        with protected():  # a cancel lands only outside this
            started.set()
            go_on.wait(10)
        doc.set_state(1, label="late edit")

    runner.submit(slow_edit)
    assert started.wait(10)
    runner.cancel("test")
    go_on.set()
    assert runner.call(lambda: doc.state) == 0 and not doc.can_undo


def test_a_busy_job_is_announced_and_stop_never_waits():
    busy = []
    r = JobRunner(60.0, on_busy=busy.append)
    stop = threading.Event()
    r.submit(_spin, stop, label="slow")
    deadline = time.monotonic() + 10
    while not busy and time.monotonic() < deadline:
        time.sleep(0.05)
    assert busy and busy[0].label == "slow"
    t0 = time.monotonic()
    r.stop()
    assert time.monotonic() - t0 < 1.0
    stop.set()
    with pytest.raises(EditorError, match="stopped"):
        r.submit(lambda: None)


def test_the_editor_process_stops_on_sigterm_while_a_job_spins(tmp_path):
    """`smartshapes edit` must exit on SIGTERM even when a job is stuck (item 1)."""
    script = tmp_path / "serve.py"
    script.write_text(
        textwrap.dedent("""
        import threading, time, sys
        from smartshapes.editor import app as appmod
        real = appmod.EditorApp.start
        def start(self):
            url = real(self)
            def spin():
                while True:
                    sum(range(1000))
            self.ui.run(spin, label="stuck job")
            return url
        appmod.EditorApp.start = start
        appmod.serve(port=0, root=sys.argv[1])
    """)
    )
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = proc.stdout.readline()
        assert "smartshapes editor: open http" in line, line
        time.sleep(1.0)  # let the stuck job start spinning
        t0 = time.monotonic()
        proc.terminate()
        proc.wait(timeout=20)
        assert time.monotonic() - t0 < 20
    finally:
        if proc.poll() is None:
            proc.kill()
