"""Stop signals (emva_ros.stop): a request first, at once on a second; SIGHUP never forces."""
import os
import signal

import pytest

from emva_ros.stop import Stopped, StopSignals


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
