"""One spec per settable value: checks, conversions, and the places that use them agree."""
import math

import pytest

from emva_ros.core.controller import ControllerSettings
from emva_ros.core.reference import EngineSettings
from emva_ros.core.settings import Spec, from_values, spec_of, specs


def test_a_spec_refuses_with_a_reason_naming_the_value():
    s = Spec('pid.kp', 1.0, 'N/m', 0.0, 10.0, doc='gain')
    assert s.check(5.0) is None and s.check(10) is None
    assert s.check(11.0) == 'pid.kp: 11.0 is outside [0.0, 10.0] N/m'
    assert s.check(math.nan) == 'pid.kp: nan is outside [0.0, 10.0] N/m'
    assert s.check('x') == "pid.kp: expected a number in [0.0, 10.0] N/m, got 'x'"
    assert s.check(True).startswith('pid.kp: expected a number')
    opened = Spec('hold', 1.0, 'A', 0.0, 5.0, lo_open=True, doc='')
    assert opened.check(0.0) == 'hold: 0.0 is outside (0.0, 5.0] A'
    whole = Spec('n', 1, '1', 1, 9, doc='')
    assert whole.check(2.5) == 'n: expected a whole number, got 2.5'
    assert whole.coerce(3.0) == 3 and isinstance(whole.coerce(3.0), int)
    assert s.coerce(3) == 3.0 and isinstance(s.coerce(3), float)
    choice = Spec('law', 'pid', choices=('pid', 'lqr'), doc='')
    assert choice.check('bogus') == "law: 'bogus' is not one of ['pid', 'lqr']"


def test_settings_are_checked_by_their_specs_on_construction():
    with pytest.raises(ValueError, match=r'flux\.beta: 0\.0 is outside \(0\.0'):
        ControllerSettings(flux_beta=0.0)
    with pytest.raises(ValueError, match=r'hold_current: -1\.0 is outside \[0\.0'):
        ControllerSettings(hold_current=-1.0)
    with pytest.raises(ValueError, match='rpm: 50.0 is outside'):
        EngineSettings(rpm=50.0)


def test_parameter_names_map_to_fields():
    s = from_values(ControllerSettings, {'pid.kp': 1e5, 'hold_current': 8.0, 'nonsense': 1})
    assert ControllerSettings().hold_current == 0.0  # 0: from the actuator
    assert s.pid_kp == 1e5 and s.hold_current == 8.0
    assert spec_of(ControllerSettings, 'pid_kp').name == 'pid.kp'
    assert [x.name for x in specs(ControllerSettings)][:4] == [
        'hold_current', 'catch_current', 'catch_delay', 'flux.beta']


def test_nodes_and_the_bench_declare_the_core_specs_not_copies():
    """The controller node's hold_current, the bench's rpm and the plant's
    real_time_factor are the core settings' specs (they used to disagree)."""
    from emva_ros.core.rig import RigSettings
    from emva_ros.nodes.controller_node import ControllerNode
    from emva_ros.nodes.plant_node import PlantNode
    from emva_ros.nodes.reference_node import ReferenceNode
    from emva_ros.tools.bench import SETTINGS
    by_name = {s.name: s for s in ControllerNode.SPECS}
    assert by_name['hold_current'] == spec_of(ControllerSettings, 'hold_current')
    assert {s.name: s for s in ReferenceNode.SPECS}['rpm'] == SETTINGS['rpm'] == \
        spec_of(EngineSettings, 'rpm')
    assert {s.name: s for s in PlantNode.SPECS}['real_time_factor'] == \
        SETTINGS['real_time_factor'] == spec_of(RigSettings, 'real_time_factor')
    # the bench's laws are the node's, plus 'external' (a controller node you start)
    assert SETTINGS['controller'].choices == by_name['controller_type'].choices + ('external',)
