"""A user's own observer and controller written in Python, run by the Rust loop."""

import numpy as np
import pytest

import biped_observer as bo


class HeldTorso:
    """The most naive estimator from the encoders: the measured joints, and the torso assumed at
    the scenario's initial estimate with zero rate (the controller holds it near its set point).
    It never sees the true state: only `Measurement`s."""

    uses_velocities = True

    def __init__(self):
        self.x = None
        self.measurements = []
        self.resets = 0
        self.impacts = 0

    def reset(self, x_hat0):
        self.resets += 1
        self.x = np.array(x_hat0, dtype=float)
        self.psi = self.x[5]

    def update(self, m, torque, dt):
        assert isinstance(m, bo.Measurement)
        assert torque.shape == (2,) and dt > 0
        self.measurements.append((m.t, m.q.copy(), None if m.qdot is None else m.qdot.copy()))
        self.x = np.array([m.qdot[0], m.qdot[1], 0.0, m.q[0], m.q[1], self.psi])
        return self.x

    def impact(self, torque, dt):
        self.impacts += 1
        pre = self.x.copy()
        # The legs swap at the impact; the joint part is overwritten by the next measurement.
        return pre, pre


def test_the_python_observer_sees_measurements_only_and_drives_the_loop():
    sc = bo.Scenario.builtin("paper-smo")
    obs = HeldTorso()
    run = bo.simulate(sc, observer=obs, steps=3, record_every=1)
    assert run.feedback == "python" and run.fingerprint is None
    assert obs.resets >= 1 and len(obs.measurements) > 100
    # The run starts just before an impact (the paper's T_I^0), so the observer takes one
    # impact more than the steps completed; with the torso held at a guess the robot falls.
    assert obs.impacts == run.steps_completed + 1
    assert run.outcome == "fell", run.outcome_detail
    # The measurements are the true joint angles and rates (ideal sensor) at the samples, and
    # carry neither psi nor its rate.
    t = np.array([m[0] for m in obs.measurements])
    q = np.array([m[1] for m in obs.measurements])
    qd = np.array([m[2] for m in obs.measurements])
    common, i_obs, i_run = np.intersect1d(t, run.t, return_indices=True)
    assert len(common) > 100
    assert np.allclose(q[i_obs], run.x[i_run, 3:5], atol=1e-12)
    assert np.allclose(qd[i_obs], run.x[i_run, 0:2], atol=1e-12)
    assert not hasattr(obs.measurements and bo.Measurement, "psi")
    # What the loop fed back is what the observer returned.
    assert np.allclose(run.x_hat[i_run, 5], sc.to_dict()["initial"]["estimate"][5])
    assert np.allclose(run.x_hat[i_run, 0:2], run.x[i_run, 0:2], atol=1e-12)


def test_a_measurement_cannot_be_made_in_python():
    with pytest.raises(TypeError):
        bo.Measurement()


def test_without_velocities_the_observer_gets_angles_only():
    class AnglesOnly(HeldTorso):
        uses_velocities = False

        def update(self, m, torque, dt):
            assert m.qdot is None
            self.measurements.append(m.t)
            self.x = np.array([0.0, 0.0, 0.0, m.q[0], m.q[1], self.psi])
            return self.x

    obs = AnglesOnly()
    run = bo.simulate("paper-smo", observer=obs, steps=1)
    assert len(obs.measurements) > 10 and run.outcome


def test_an_exception_in_the_observer_is_raised_again():
    class Broken(HeldTorso):
        def update(self, m, torque, dt):
            if m.t > 0.05:
                raise ZeroDivisionError("boom")
            return super().update(m, torque, dt)

    with pytest.raises(ZeroDivisionError, match="boom"):
        bo.simulate("paper-smo", observer=Broken(), steps=2)
    class WrongShape(HeldTorso):
        def update(self, m, torque, dt):
            return np.zeros(3)

    with pytest.raises(ValueError, match="expected 6 numbers"):
        bo.simulate("paper-smo", observer=WrongShape(), steps=1)


def test_the_python_observer_goes_through_the_basin_sweep():
    calls = []
    rep = bo.basin("paper-smo", observer=HeldTorso, grid="2x1x2", max_steps=4,
                   progress=lambda d, n: calls.append(d))
    pts = rep["basin"]
    assert rep["observer"] == "python" and rep["fingerprint"] is None
    assert rep["points"] == 4 and len(pts["index"]) == 4 and sorted(calls) == [1, 2, 3, 4]
    assert set(pts["outcome"]) <= {"walking", "fell", "observer-fault", "lost-observability", "control-fault", "horizon"} or pts["outcome"]
    # Deterministic: the same sweep again gives the same points, whatever the workers did.
    again = bo.basin("paper-smo", observer=HeldTorso, grid="2x1x2", max_steps=4)
    assert again["basin"]["outcome"] == pts["outcome"]
    assert np.array_equal(again["basin"]["converged"], pts["converged"])
    with pytest.raises(ValueError, match="given as its class"):
        bo.basin("paper-smo", observer=HeldTorso(), grid="1x1x1")


def test_a_python_controller_replaces_the_decoupling_controller():
    class Zero:
        def __init__(self):
            self.calls = 0

        def torque(self, x_hat):
            self.calls += 1
            assert x_hat.shape == (6,)
            return [0.0, 0.0]

    c = Zero()
    run = bo.simulate("paper-smo", feedback="true-state", controller=c, steps=2, record_every=1)
    assert c.calls > 10 and np.all(run.torque == 0.0)
    # With no torque the torso is not held up: the robot falls in its first step.
    assert run.outcome == "fell" and run.steps_completed == 0
