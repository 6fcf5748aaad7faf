"""
Each node declares exactly the parameters the table says it reads, with their defaults.

The nodes are built in this process (helpers.in_process); the path type's keys follow
path.type and the chosen law's own parameters controller.law, beside rclpy's own.
"""

from helpers import in_process, PAPER
from omp_control.parameters import (
    COMPASS_NODE, default_of, DETECTOR_NODE, MASTER_NODE, PATH_KEYS, PLANT_NODE, read_by,
    RECORDER_NODE, SERVO_NODE)
from omp_control.registry import own_parameters
from omp_nodes.backstepping_master import MasterNode
from omp_nodes.bag_recorder import BagRecorderNode
from omp_nodes.compass import CompassNode
from omp_nodes.line_detector import LineDetectorNode
from omp_nodes.plant_sim import PlantSimNode
from omp_nodes.wheel_servo import WheelServoNode
import pytest
from rclpy.parameter import Parameter

FIXTURE = PAPER.parent.parent / 'test' / 'fixtures' / 'paper_circle_bd4690f.yaml'
NODES = {MASTER_NODE: MasterNode, PLANT_NODE: PlantSimNode, SERVO_NODE: WheelServoNode,
         DETECTOR_NODE: LineDetectorNode, COMPASS_NODE: CompassNode,
         RECORDER_NODE: BagRecorderNode}
ROS_OWN = {'use_sim_time', 'start_type_description_service'}  # every rclpy node's


def given(name: str, tmp_path) -> dict:
    """Return what a node is given per run: its wheel, its bag folder."""
    return {SERVO_NODE: {'wheel': 2}, RECORDER_NODE: {'bag.folder': str(tmp_path / 'bag')}}.get(
        name, {})


def expected(name: str, law: str = 'backstepping') -> set[str]:
    names = {s.name for s in read_by(name)}
    if 'path.type' in names:
        names |= {s.name for s in PATH_KEYS['circle']}
    if 'controller.law' in names:
        names |= {s.name for s in own_parameters(law)}
    return names | ROS_OWN


def declared(node) -> set[str]:
    return set(node.list_parameters([], 0).names)


@pytest.mark.parametrize('name', NODES)
def test_a_node_declares_what_the_table_says_it_reads(name, tmp_path, domain):
    with in_process(NODES[name], tmp_path, domain, given(name, tmp_path),
                    config=()) as (node, _):
        assert declared(node) == expected(name)


def test_plant_sim_declares_no_gain_and_no_reference(tmp_path, domain):
    over = {'controller.law': 'mppi'}
    with in_process(PlantSimNode, tmp_path, domain, over, config=()) as (node, _):
        for absent in ('controller.K1', 'controller.law', 'controller.mppi.samples',
                       'reference.v_R', 'master.error_source'):
            assert not node.has_parameter(absent)
        assert node.cfg.duration == default_of('simulation.duration')


def test_the_master_declares_the_chosen_laws_own_and_not_the_plants(tmp_path, domain):
    over = {'controller.law': 'mppi', 'controller.mppi.samples': 50}
    with in_process(MasterNode, tmp_path, domain, over, config=()) as (node, _):
        assert declared(node) == expected(MASTER_NODE, 'mppi')
        assert node.get_parameter('controller.mppi.samples').value == 50
        mppi_dt = next(s for s in own_parameters('mppi') if s.name == 'controller.mppi.dt')
        assert node.get_parameter('controller.mppi.dt').value == mppi_dt.default
        for absent in ('plant.scale_m', 'plant.dead_zone', 'simulation.duration',
                       'initial.pose', 'controller.mpc.q'):
            assert not node.has_parameter(absent)


def test_a_node_takes_the_file_of_an_earlier_release(tmp_path, domain):
    """Its values as given, the parameters added since at their defaults."""
    with in_process(MasterNode, tmp_path, domain, {'controller.period': 0.075},
                    config=(FIXTURE,)) as (node, _):
        assert node.get_parameter('platform.m').value == 4.5
        assert node.get_parameter('controller.period').value == 0.075
        assert node.get_parameter('master.plan_blend').value == default_of('master.plan_blend')


def test_a_node_reads_a_laws_old_parameter_name_as_its_new_one(tmp_path, domain, capfd):
    over = {'controller.law': 'computed_torque', 'controller.kp': [1.0, 2.0, 3.0]}
    with in_process(MasterNode, tmp_path, domain, over, config=()) as (node, _):
        assert list(node.get_parameter('controller.computed_torque.kp').value) == [1.0, 2.0, 3.0]
        assert not node.has_parameter('controller.kp')
        assert node.core.controller.kp == (1.0, 2.0, 3.0)
    logged = [line for line in capfd.readouterr().err.splitlines() if 'deprecated' in line]
    assert len(logged) == 1 and logged[0].endswith(
        'controller.kp is deprecated, use controller.computed_torque.kp (the old name is read '
        'for one release)'), logged


def test_an_arrays_element_bounds_are_described_and_enforced(tmp_path, domain):
    with in_process(PlantSimNode, tmp_path, domain, config=()) as (node, _):
        described = node.describe_parameter('camera.glare_offset')
        assert described.additional_constraints == 'each in [-1, 1] m'
        refused = node.set_parameters([Parameter('camera.glare_offset', value=[1e9, 0.0])])
        assert not refused[0].successful and 'element 0 must be in [-1, 1] m' in refused[0].reason
        assert list(node.get_parameter('camera.glare_offset').value) == [0.0, 0.0]
