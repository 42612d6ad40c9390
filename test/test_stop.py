"""Stop signals (emva_ros.stop): a request first, at once on a second; SIGHUP never forces;
a child stopped with SIGINT, killed if it does not go."""
import os
import signal
import subprocess
import sys
import time

import pytest

from emva_ros.stop import Stopped, StopSignals, stop_process


def test_a_second_sigint_stops_at_once_repeated_sighups_never_do():
    with StopSignals() as stop:
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGHUP)  # the kernel's parent-death signal, repeated
        assert stop.requested and stop.exit_code == 129
        with pytest.raises(Stopped):
            os.kill(os.getpid(), signal.SIGINT)
    with StopSignals() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.exit_code == 143
        with pytest.raises(Stopped):
            os.kill(os.getpid(), signal.SIGTERM)


@pytest.mark.timeout(30)
def test_a_child_that_ignores_its_sigint_is_killed_and_said_so():
    """A child that exits on SIGINT is stopped by it (True); one that ignores it is killed
    after the timeout (False), not waited on for ever. The polite child sets Python's
    SIGINT handler itself: started from a background shell job (``cmd &``, as a CI
    script may run the suite) every process inherits SIGINT ignored, and Python keeps
    an inherited SIG_IGN (this test failed so, its child's /proc SigIgn 0x1001007:
    SIGHUP, SIGINT, SIGQUIT, SIGPIPE, SIGXFSZ). The executables install their own
    handlers (``StopSignals``): test_executables stops one started so."""
    code = ('import signal, sys, time; {} ; print("up", flush=True); time.sleep(60)')
    polite = subprocess.Popen([sys.executable, '-c', code.format(
        'signal.signal(signal.SIGINT, signal.default_int_handler)')], stdout=subprocess.PIPE)
    deaf = subprocess.Popen([sys.executable, '-c', code.format(
        'signal.signal(signal.SIGINT, signal.SIG_IGN)')], stdout=subprocess.PIPE)
    for proc in (polite, deaf):
        assert proc.stdout.readline() == b'up\n'  # its handler is in place
    assert stop_process(polite, 5.0) and polite.returncode != 0
    t0 = time.monotonic()
    assert not stop_process(deaf, 0.5) and deaf.returncode == -signal.SIGKILL
    assert time.monotonic() - t0 < 5.0
    assert stop_process(deaf)  # already gone
    for proc in (polite, deaf):
        proc.stdout.close()
