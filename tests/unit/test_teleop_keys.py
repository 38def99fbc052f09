"""collab-uav teleop's pure key logic: terminal bytes → keys → reference changes, commands."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest

from collab_uav_tools.commands.teleop import Command, KeyDecoder, TeleopKeys


def test_decoder_names_arrows_page_keys_and_letters():
    keys = KeyDecoder().feed('\x1b[A\x1b[B\x1b[C\x1b[D\x1b[5~\x1b[6~ tlqad')
    assert keys == ['up', 'down', 'right', 'left', 'page_up', 'page_down', 'space', 'takeoff',
                    'land', 'quit', 'yaw_left', 'yaw_right']


def test_decoder_accepts_application_mode_arrows():
    assert KeyDecoder().feed('\x1bOA\x1bOD') == ['up', 'left']


def test_decoder_keeps_a_sequence_cut_between_two_reads():
    decoder = KeyDecoder()
    assert decoder.feed('\x1b[') == []
    assert decoder.feed('5') == []
    assert decoder.feed('~\x1b') == ['page_up']
    assert decoder.feed('[A') == ['up']


def test_decoder_drops_unknown_sequences_without_eating_the_next_key():
    assert KeyDecoder().feed('\x1b[15~t') == ['unknown', 'takeoff']  # F5, then t
    assert KeyDecoder().feed('x') == ['unknown']


def test_ctrl_c_and_ctrl_d_quit_even_in_raw_mode():
    assert KeyDecoder().feed('\x03\x04') == ['quit', 'quit']


def test_arrows_move_the_reference_by_the_step_in_map_when_heading_east():
    keys = TeleopKeys(step_m=0.5, initial=(1.75, 0.0, 1.0))
    assert keys.handle('up') == Command('reference', (2.25, 0.0, 1.0, 0.0))
    assert keys.handle('left').reference == (2.25, 0.5, 1.0, 0.0)
    assert keys.handle('right').reference == (2.25, 0.0, 1.0, 0.0)
    assert keys.handle('down').reference == (1.75, 0.0, 1.0, 0.0)


def test_forward_follows_the_reference_heading():
    keys = TeleopKeys(step_m=1.0, initial=(0.0, 0.0, 1.0, math.pi / 2))  # facing north (+y)
    x, y, z, yaw = keys.handle('up').reference
    assert (x, y, z) == pytest.approx((0.0, 1.0, 1.0))
    x, y, _, _ = keys.handle('left').reference  # left of north is west (-x)
    assert (x, y) == pytest.approx((-1.0, 1.0))


def test_page_keys_climb_and_descend_but_never_below_the_minimum_height():
    keys = TeleopKeys(step_m=0.25, initial=(0.0, 0.0, 0.5), min_height_m=0.3)
    assert keys.handle('page_up').reference[2] == pytest.approx(0.75)
    keys.handle('page_down')
    keys.handle('page_down')
    assert keys.handle('page_down').reference[2] == pytest.approx(0.3)


def test_space_holds_the_current_reference():
    keys = TeleopKeys(step_m=0.25, initial=(1.0, 2.0, 1.5, 0.3))
    keys.handle('up')
    before = keys.reference
    assert keys.handle('space') == Command('reference', before)
    assert keys.reference == before


def test_yaw_keys_turn_and_wrap():
    keys = TeleopKeys(yaw_step_rad=math.radians(100), initial=(0.0, 0.0, 1.0, math.radians(170)))
    assert math.degrees(keys.handle('yaw_left').reference[3]) == pytest.approx(-90.0)
    assert math.degrees(keys.handle('yaw_right').reference[3]) == pytest.approx(170.0)


def test_takeoff_land_quit_do_not_change_the_reference():
    keys = TeleopKeys(initial=(0.0, 0.0, 1.0))
    assert keys.handle('takeoff') == Command('takeoff')
    assert keys.handle('land') == Command('land')
    assert keys.handle('quit') == Command('quit')
    assert keys.reference == (0.0, 0.0, 1.0, 0.0)


def test_moves_before_any_reference_is_known_wait_and_unknown_keys_do_nothing():
    keys = TeleopKeys()
    assert keys.handle('up') == Command('wait')
    assert keys.handle('space') == Command('wait')
    assert keys.handle('takeoff') == Command('takeoff')  # taking off needs no reference
    keys.set_reference((1.0, 0.0, 1.0))
    assert keys.handle('unknown') == Command('none')
    assert keys.reference == (1.0, 0.0, 1.0, 0.0)


@pytest.mark.parametrize('bad', [0.0, -0.1, math.nan, math.inf])
def test_bad_step_is_a_value_error(bad):
    with pytest.raises(ValueError, match='step'):
        TeleopKeys(step_m=bad)


def test_bad_reference_is_a_value_error():
    with pytest.raises(ValueError):
        TeleopKeys().set_reference((1.0, math.nan, 1.0))
    with pytest.raises(ValueError):
        TeleopKeys().set_reference((1.0, 2.0))


def test_key_logic_imports_no_ros():
    code = ('import sys; import collab_uav_tools.commands.teleop; '
            'bad = [m for m in sys.modules if m.startswith(("rclpy", "geometry_msgs", '
            '"std_msgs"))]; print(bad); sys.exit(1 if bad else 0)')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_f_and_r_are_the_single_drone_takeoff_keys_and_keep_the_reference():
    assert KeyDecoder().feed('frt') == ['takeoff_front', 'takeoff_rear', 'takeoff']
    keys = TeleopKeys(initial=(0.0, 0.0, 1.0))
    assert keys.handle('takeoff_front') == Command('takeoff_front')
    assert keys.handle('takeoff_rear') == Command('takeoff_rear')
    assert keys.reference == (0.0, 0.0, 1.0, 0.0)
