"""LQR design, AR.Drone model and paper-convention tests (issue 2: Tables 3 and 4)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg
import yaml

from collab_uav_control import gains_cli, identification
from collab_uav_control.lqr_design import (
    LqrDesignError,
    closed_loop_eigenvalues,
    default_weights_path,
    design_gains,
    discretize_zoh,
    dlqr_gain,
    load_lqr_weights,
    weights_from_dict,
)
from collab_uav_control.model import (
    ModelError,
    default_model_path,
    load_model,
    model_from_dict,
)
from collab_uav_control.paper_convention import (
    AXES,
    VEHICLES,
    from_paper_convention,
    model_to_paper_convention,
    paper_gains,
    paper_weights,
    to_paper_convention,
)

TS = 0.065
TABLE_TOL = 5e-4


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def weights():
    return load_lqr_weights()


@pytest.fixture(scope="module")
def gains(model, weights):
    return design_gains(model, weights)


@pytest.fixture()
def model_dict():
    return yaml.safe_load(default_model_path().read_text(encoding="utf-8"))


# ---------------------------------------------------------------- analytic oracles


def test_zoh_of_scalar_system_matches_closed_form():
    alpha, beta = -0.7, 2.0
    ad, bd = discretize_zoh(np.array([[alpha]]), np.array([[beta]]), TS)
    assert ad[0, 0] == pytest.approx(math.exp(alpha * TS), rel=1e-12)
    assert bd[0, 0] == pytest.approx(beta * (math.exp(alpha * TS) - 1.0) / alpha, rel=1e-12)


def test_zoh_matches_python_control_c2d(model):
    for axis in AXES:
        ax = model.axis(axis)
        d = control.c2d(control.ss(ax.A, ax.B, np.eye(ax.n_states), 0), TS, "zoh")
        ad, bd = discretize_zoh(ax.A, ax.B, TS)
        np.testing.assert_allclose(ad, d.A, atol=1e-12)
        np.testing.assert_allclose(bd, d.B, atol=1e-12)


def test_scalar_discrete_lqr_matches_closed_form_dare_solution():
    alpha, beta, q, r = 0.4, 1.5, 2.0, 0.3  # open-loop unstable
    a = math.exp(alpha * TS)
    b = beta * (a - 1.0) / alpha
    # P solves b^2 P^2 + (r - q b^2 - a^2 r) P - q r = 0 (positive root)
    c1 = r - q * b * b - a * a * r
    p = (-c1 + math.sqrt(c1 * c1 + 4.0 * b * b * q * r)) / (2.0 * b * b)
    k_expected = a * b * p / (r + b * b * p)
    k = dlqr_gain(np.array([[alpha]]), np.array([[beta]]), np.array([[q]]), r, TS)
    assert k.shape == (1, 1)
    assert k[0, 0] == pytest.approx(k_expected, rel=1e-9)
    assert abs(a - b * k[0, 0]) < 1.0


def test_double_integrator_closed_form_matches_continuous_riccati():
    q1, q2, r = 3.0, 1.0, 25.0
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    p = scipy.linalg.solve_continuous_are(a, b, np.diag([q1, q2]), np.array([[r]]))
    k_care = (b.T @ p / r).ravel()
    k_formula = np.array([math.sqrt(q1 / r), math.sqrt(q2 / r + 2.0 * math.sqrt(q1 / r))])
    np.testing.assert_allclose(k_care, k_formula, rtol=1e-9)


def test_discrete_lqr_tends_to_continuous_lqr_for_small_sample_time():
    # With Q*ts and R*ts the sampled cost approximates the integral cost (eq. 18).
    q1, q2, r, ts = 3.0, 1.0, 25.0, 1e-3
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    k = dlqr_gain(a, b, np.diag([q1, q2]) * ts, r * ts, ts).ravel()
    k_formula = np.array([math.sqrt(q1 / r), math.sqrt(q2 / r + 2.0 * math.sqrt(q1 / r))])
    np.testing.assert_allclose(k, k_formula, rtol=2e-3)


def test_dlqr_gain_matches_scipy_discrete_riccati_on_random_systems():
    rng = np.random.default_rng(20260214)
    for _ in range(5):
        n = 4
        a = rng.normal(size=(n, n))
        b = rng.normal(size=(n, 1))
        q = np.diag(rng.uniform(0.1, 3.0, size=n))
        r = np.array([[rng.uniform(0.5, 50.0)]])
        ad, bd = discretize_zoh(a, b, TS)
        p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
        k_ref = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        np.testing.assert_allclose(dlqr_gain(a, b, q, r, TS), k_ref, rtol=1e-7, atol=1e-10)


def test_dlqr_gain_rejects_wrong_weight_shape_and_unstabilisable_system():
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    with pytest.raises(LqrDesignError, match="Q must be 2x2"):
        dlqr_gain(a, b, np.eye(3), 1.0, TS)
    with pytest.raises(LqrDesignError):
        # unstable mode (pole +1) that the input cannot reach
        dlqr_gain(np.array([[1.0, 0.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]),
                  np.eye(2), 1.0, TS)
    with pytest.raises(LqrDesignError, match="ts must be > 0"):
        discretize_zoh(a, b, 0.0)


# ---------------------------------------------------------------- paper tables


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("axis", AXES)
def test_designed_gains_reproduce_paper_tables_3_and_4(gains, vehicle, axis):
    k_paper = to_paper_convention(vehicle, axis, gains[vehicle][axis])
    table = paper_gains()[vehicle][axis]
    assert k_paper.shape == table.shape
    diff = np.abs(k_paper - table)
    assert np.all(diff <= TABLE_TOL), f"{vehicle}.{axis}: {k_paper} vs {table} (max {diff.max()})"


def test_lqr_yaml_holds_tables_1_and_2(weights):
    for vehicle, axes in paper_weights().items():
        for axis, (q, r) in axes.items():
            w = weights.get(vehicle, axis)
            assert w.q_diag == tuple(q)
            assert w.r == r


def test_rear_gains_are_front_design_with_opposite_input_sign(model, weights, gains):
    # Rear relative model is (A, -B): for the same weights every gain flips sign.
    for axis in AXES:
        ax = model.axis(axis)
        w = weights.get("rear", axis)
        k_same_model = dlqr_gain(ax.A, ax.B, w.Q, w.R, model.ts).ravel()
        np.testing.assert_allclose(gains["rear"][axis], -k_same_model, rtol=1e-12)


def test_paper_tables_have_opposite_signs_front_and_rear():
    t = paper_gains()
    for axis in AXES:
        assert np.all(np.sign(t["front"][axis]) == -np.sign(t["rear"][axis]))


def test_position_gain_follows_discrete_return_difference(model, weights, gains):
    # K1 = sqrt(q1 / (R + Bd' P Bd)) for a plant whose position integrates its velocity.
    for axis in AXES:
        ax = model.axis(axis)
        w = weights.get("front", axis)
        ad, bd = discretize_zoh(ax.A, ax.B, model.ts)
        p = scipy.linalg.solve_discrete_are(ad, bd, w.Q, w.R)
        k1 = math.sqrt(w.q_diag[0] / (w.r + float((bd.T @ p @ bd)[0, 0])))
        assert abs(gains["front"][axis][0]) == pytest.approx(k1, rel=1e-6)


# ---------------------------------------------------------------- conventions


def test_paper_convention_round_trip_is_identity():
    rng = np.random.default_rng(7)
    for vehicle in VEHICLES:
        for axis in AXES:
            k = rng.normal(size=2 if axis == "z" else 4)
            np.testing.assert_array_equal(
                from_paper_convention(vehicle, axis, to_paper_convention(vehicle, axis, k)), k)


def test_gain_of_paper_convention_model_equals_converted_gain(model, weights):
    # dlqr is equivariant under the diagonal sign transform: converting the model or the
    # gain must give the same paper-convention gain.
    for axis in AXES:
        ax = model.axis(axis)
        w = weights.get("front", axis)
        ap, bp = model_to_paper_convention(axis, ax.A, ax.B)
        k_from_paper_model = dlqr_gain(ap, bp, w.Q, w.R, TS).ravel()
        k_code = dlqr_gain(ax.A, ax.B, w.Q, w.R, TS).ravel()
        np.testing.assert_allclose(k_from_paper_model, to_paper_convention("front", axis, k_code),
                                   rtol=1e-10, atol=1e-14)
        a2, b2 = model_to_paper_convention(axis, ap, bp)
        np.testing.assert_array_equal(a2, ax.A)
        np.testing.assert_array_equal(b2, ax.B)


def test_paper_convention_x_model_matches_devkit_signs(model):
    # In the paper/DevKit convention a positive pitch command pitches nose-up and nose-up
    # decelerates: theta/u > 0 and u/theta < 0 (DevKit ssPitch2U = -6.15/(s+0.665)).
    ap, bp = model_to_paper_convention("x", model.x.A, model.x.B)
    assert bp[2, 0] > 0.0 and ap[1, 2] < 0.0
    ap, bp = model_to_paper_convention("y", model.y.A, model.y.B)
    assert bp[2, 0] > 0.0 and ap[1, 2] > 0.0


@pytest.mark.parametrize("axis,velocity_state", [("x", 1), ("y", 1), ("z", 1)])
def test_positive_command_moves_vehicle_in_rep103_positive_direction(model, axis, velocity_state):
    # cmd_vel.linear.x > 0 -> forward, linear.y > 0 -> left, linear.z > 0 -> up.
    ax = model.axis(axis)
    sys_c = control.ss(ax.A, ax.B, np.eye(ax.n_states), 0)
    t = np.linspace(0.0, 3.0, 301)
    resp = control.step_response(sys_c, t)
    velocity = np.squeeze(resp.outputs[velocity_state])
    position = np.squeeze(resp.outputs[0])
    assert velocity[-1] > 0.0 and position[-1] > 0.0


def test_convention_rejects_unknown_axis_and_wrong_length():
    with pytest.raises(ValueError, match="unknown axis"):
        to_paper_convention("front", "w", [1.0, 2.0])
    with pytest.raises(ValueError, match="unknown vehicle"):
        to_paper_convention("middle", "x", [1.0] * 4)
    with pytest.raises(ValueError, match="4 states"):
        to_paper_convention("front", "x", [1.0, 2.0])


# ---------------------------------------------------------------- stability


def test_all_designed_loops_are_stable(model, gains):
    for vehicle in VEHICLES:
        for axis in AXES:
            ax = model.axis(axis)
            if vehicle == "rear":
                ax = ax.relative()
            eig = closed_loop_eigenvalues(ax.A, ax.B, gains[vehicle][axis].reshape(1, -1),
                                          model.ts)
            assert np.max(np.abs(eig)) < 1.0, f"{vehicle}.{axis}: {eig}"


def test_closed_loop_eigenvalues_detect_a_destabilising_gain(model):
    eig = closed_loop_eigenvalues(model.z.A, model.z.B, np.array([[-1.0, 0.0]]), model.ts)
    assert np.max(np.abs(eig)) > 1.0


# ---------------------------------------------------------------- model file


def test_model_holds_vehicle_limits_and_sample_time(model):
    assert model.ts == pytest.approx(0.065)
    assert model.limits.euler_angle_max == pytest.approx(math.radians(12.0))
    assert model.limits.control_vz_max == pytest.approx(0.7)
    assert model.limits.control_yaw == pytest.approx(math.radians(100.0))
    assert model.x.state_names == ("x", "vx", "pitch", "pitch_rate_state")
    assert model.z.B.shape == (2, 1) and model.y.A.shape == (4, 4)


def _write(tmp_path: Path, data) -> Path:
    p = tmp_path / "model.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


def test_model_missing_key_error_names_the_key(tmp_path, model_dict):
    del model_dict["axes"]["x"]["A"]
    with pytest.raises(ModelError, match=r"key 'axes\.x\.A': missing"):
        load_model(_write(tmp_path, model_dict))
    d2 = yaml.safe_load(default_model_path().read_text(encoding="utf-8"))
    del d2["ts"]
    with pytest.raises(ModelError, match="key 'ts': missing"):
        model_from_dict(d2)


def test_model_wrong_shape_error_names_the_key(model_dict):
    model_dict["axes"]["y"]["B"] = [[0.0], [1.0]]
    with pytest.raises(ModelError, match=r"key 'axes\.y\.B': expected a list of 4 lists of 1 numbers"):
        model_from_dict(model_dict)


def test_model_nan_error_names_the_key(model_dict):
    bad = copy.deepcopy(model_dict)
    bad["axes"]["z"]["A"][1][1] = float("nan")
    with pytest.raises(ModelError, match=r"key 'axes\.z\.A\[1\]\[1\]': must be finite"):
        model_from_dict(bad)
    bad = copy.deepcopy(model_dict)
    bad["axes"]["x"]["tf"]["c"] = float("nan")
    with pytest.raises(ModelError, match=r"key 'axes\.x\.tf\.c': must be finite"):
        model_from_dict(bad)


def test_model_rejects_matrices_inconsistent_with_transfer_functions(model_dict):
    model_dict["axes"]["x"]["tf"]["g"] = 2.0 * model_dict["axes"]["x"]["tf"]["g"]
    with pytest.raises(ModelError, match=r"key 'axes\.x\.A': disagrees with axes\.x\.tf"):
        model_from_dict(model_dict)


def test_model_file_errors_are_typed(tmp_path):
    with pytest.raises(ModelError, match="absent.yaml: configuration file not found"):
        load_model(tmp_path / "absent.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("axes: [unclosed", encoding="utf-8")
    with pytest.raises(ModelError, match="not valid YAML"):
        load_model(p)
    with pytest.raises(ModelError, match="expected a mapping, got a list"):
        model_from_dict([1, 2])


def test_weights_validation_names_the_key():
    good = yaml.safe_load(default_weights_path().read_text(encoding="utf-8"))
    bad = copy.deepcopy(good)
    del bad["rear"]["y"]["R"]
    with pytest.raises(LqrDesignError, match=r"rear\.y\.R"):
        weights_from_dict(bad)
    bad = copy.deepcopy(good)
    bad["front"]["z"]["Q"] = [3.0, 1.0, 1.0]
    with pytest.raises(LqrDesignError, match=r"key 'front\.z\.Q': expected a list of 2"):
        weights_from_dict(bad)
    bad = copy.deepcopy(good)
    bad["front"]["x"]["R"] = 0.0
    with pytest.raises(LqrDesignError, match=r"key 'front\.x\.R': must be > 0"):
        weights_from_dict(bad)


# ---------------------------------------------------------------- identification


# What the fit determines, and so what a regeneration must reproduce: the gain tables are known to
# SIGMA (half their last digit), and each parameter to its 1-sigma uncertainty from the fit's
# covariance (Gauss-Newton, tables plus prior).  Another CPU's LAPACK moves a weakly identified
# parameter by ~1e-6 relative (~1e-4 of its sigma); a changed fit moves it by a sizeable fraction.
PARAM_SIGMA_FRACTION = 0.01
GAIN_ATOL = 1e-6


def _signed_fit_params(tf: dict, axis: str) -> dict[str, float]:
    """Magnitude parameters of an axis from a model file's tf block (code-signed)."""
    return {k: abs(float(tf[k])) for k in identification.DEVKIT[axis]}


def _fit_relative_sigma(axis: str, params: dict[str, float]) -> dict[str, float]:
    """1-sigma relative uncertainty of each parameter: sqrt(diag((J^T J)^-1)) in log-parameters,
    J the Jacobian of the fit's own residual vector (tables / SIGMA, prior) at ``params``."""
    names = list(params)
    p = np.array([params[k] for k in names])
    table = paper_gains()

    def tables(lp: np.ndarray) -> np.ndarray:
        g = identification.paper_axis_gains(axis, dict(zip(names, p * np.exp(lp), strict=True)))
        return np.concatenate([g[v] - table[v][axis] for v in VEHICLES]) / identification.SIGMA

    h = 1e-6
    step = np.eye(len(names)) * h
    jac = np.column_stack([(tables(step[i]) - tables(-step[i])) / (2 * h)
                           for i in range(len(names))])
    jac = np.vstack([jac, identification.DEFAULT_PRIOR_WEIGHT * np.eye(len(names))])
    cov = np.linalg.inv(jac.T @ jac)
    return dict(zip(names, np.sqrt(np.diag(cov)), strict=True))


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("identification") / "regen.yaml"
    assert identification.main(["--output", str(out)]) == 0
    return out


def test_identification_regenerates_the_stored_model(regenerated, model, weights, gains):
    """Judged by behaviour, not by the stored file's last digits (which another CPU's rounding
    changes): the regenerated model reproduces Tables 3/4 as well as the stored one, designs the
    same gains to 1e-6, and each parameter agrees to a hundredth of what the fit determines."""
    stored_doc = yaml.safe_load(default_model_path().read_text(encoding="utf-8"))
    regen_doc = yaml.safe_load(regenerated.read_text(encoding="utf-8"))
    regen = load_model(regenerated)
    table = paper_gains()
    regen_gains = design_gains(regen, weights)
    for axis in AXES:
        stored_p = _signed_fit_params(stored_doc["axes"][axis]["tf"], axis)
        regen_p = _signed_fit_params(regen_doc["axes"][axis]["tf"], axis)
        sigma = _fit_relative_sigma(axis, stored_p)
        for k, v in stored_p.items():
            assert abs(math.log(regen_p[k] / v)) <= PARAM_SIGMA_FRACTION * sigma[k], \
                (axis, k, regen_p[k], v, sigma[k])
        # the tables, as well as the stored model reproduces them (within a tenth of SIGMA)
        errs = identification.paper_axis_gains(axis, regen_p)
        worst = max(float(np.max(np.abs(errs[v] - table[v][axis]))) for v in VEHICLES)
        stored_worst = stored_doc["axes"][axis]["table_max_error"]
        assert worst <= stored_worst + 0.1 * identification.SIGMA, (axis, worst, stored_worst)
        assert worst <= TABLE_TOL
        for vehicle in VEHICLES:
            np.testing.assert_allclose(regen_gains[vehicle][axis], gains[vehicle][axis],
                                       rtol=0, atol=GAIN_ATOL, err_msg=f"{vehicle} {axis}")


def test_regeneration_check_catches_a_changed_fit(model_dict):
    """The parameter bound is not vacuous: the same fit with a prior weight of 27 instead of 30
    (a deliberate change of the identification) moves some parameter beyond it."""
    fit = identification.fit_axis("x", prior_weight=27.0)
    stored_p = _signed_fit_params(model_dict["axes"]["x"]["tf"], "x")
    sigma = _fit_relative_sigma("x", stored_p)
    worst = max(abs(math.log(fit.params[k] / v)) / sigma[k] for k, v in stored_p.items())
    assert worst > PARAM_SIGMA_FRACTION, worst


def test_devkit_pitch_model_alone_reproduces_the_x_tables():
    # Finding documented in docs/model_identification.md: with the state
    # [x, u, theta, theta_dot - b1 u] the DevKit pitch model needs no fit.
    assert identification.max_table_error("x", identification.DEVKIT["x"]) < 1e-4


def test_devkit_roll_model_alone_does_not_reproduce_the_y_tables():
    assert identification.max_table_error("y", identification.DEVKIT["y"]) > 1e-2


# ---------------------------------------------------------------- CLI


def test_gains_cli_json_prints_exact_structure(capsys):
    assert gains_cli.run(["--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"front", "rear"}
    for vehicle in VEHICLES:
        assert set(doc[vehicle]) == {"x", "y", "z"}
        for axis in AXES:
            table = paper_gains()[vehicle][axis]
            assert len(doc[vehicle][axis]) == table.size
            assert np.max(np.abs(np.array(doc[vehicle][axis]) - table)) <= TABLE_TOL


def test_gains_cli_text_shows_paper_values_and_difference(capsys):
    assert gains_cli.run([]) == 0
    out = capsys.readouterr().out
    assert "-0.0753" in out and "-0.3823" in out and "largest absolute difference" in out


def test_gains_cli_bad_arguments_exit_2_with_one_line(capsys):
    assert gains_cli.run(["--no-such-option"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unrecognized" in err
    assert gains_cli.run(["--tolerance", "-1"]) == 2


def test_gains_cli_help_exits_0(capsys):
    assert gains_cli.run(["--help"]) == 0
    assert "Table" in capsys.readouterr().out


def test_gains_cli_bad_model_file_exits_2(tmp_path, capsys):
    assert gains_cli.run(["--model", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml: configuration file not found" in capsys.readouterr().err


def test_simulator_layout_blocks_must_agree_with_axis_tf(model_dict):
    # The simulator reads pitch/roll/...; the LQR reads axes.*: they must not drift apart.
    assert model_dict["roll"]["num"][1] == pytest.approx(-model_dict["axes"]["y"]["tf"]["b0"])
    model_dict["roll"]["num"][1] *= 1.1
    with pytest.raises(ModelError, match="key 'roll': disagrees"):
        model_from_dict(model_dict)


def test_state_from_measurements_applies_unit_scale_and_feedthrough(model):
    y = model.y
    st = y.state_from_measurements(1.0, 0.5, attitude=0.1, attitude_rate=0.2, previous_input=0.3)
    scale = y.tf["attitude_state_scale"]
    np.testing.assert_allclose(
        st, [1.0, 0.5, 0.1 / scale, (0.2 - y.tf["b1"] * 0.3) / scale], rtol=1e-12)
    z = model.z.state_from_measurements(2.0, 0.4, previous_input=0.5)
    np.testing.assert_allclose(z, [2.0, 0.4 - model.z.tf["b1"] * 0.5])
    # The continuous model's rate state is consistent with the realisation: at rest with a
    # held input u, att' = w + b1 u, i.e. the measured rate is w + b1 u.
    x = model.x
    w = x.state_from_measurements(0.0, 0.0, 0.0, attitude_rate=0.7, previous_input=0.2)[3]
    assert w + x.B[2, 0] * 0.2 == pytest.approx(0.7)
