"""One contact model (issue 16): the planners and the simulator use the same ContactModel, handed whole from
SimParams; a run records it once (config.json ``sim.contact``)."""

from __future__ import annotations

import json

from gaitlab.experiments import ReplayOptions, experiment_1, load_replay_trial, plan_replay, urdf_for
from gaitlab.model import preset
from gaitlab.model.contact import ContactModel
from gaitlab.sim.params import SimParams

#: A contact model unlike the default in every field, so that any planner falling back to a default shows.
SOFT = ContactModel(sphere_stiffness_n_m=1.5e5, sphere_damping_n_s_m=900.0, heel_stiffness_n_m=1.4e5,
                    heel_damping_n_s_m=800.0, friction=0.8, toe_stiffness_nm_rad=30.0,
                    toe_damping_nm_s_rad=1.2, gravity_m_s2=9.7)


def test_the_replay_is_planned_for_the_simulators_contact():
    params = SimParams(contact=SOFT)
    options = ReplayOptions(strides=1, params=params)
    trial, replay = load_replay_trial(options, params.dt_s)
    plan, ff, model, _ = plan_replay(replay, preset("wilson"), (), "stance", params,
                                     urdf_for(preset("wilson"), rig=True))
    assert plan.contact is params.contact  # handed whole, not rebuilt from numbers
    assert plan.report["params"]["contact"] is params.contact
    # the loads are the world's: over a whole cycle the planned vertical force averages M g with its g (within 2 %;
    # with the default g it would be 1.1 % off)
    mass_from_force = ff.foot_force_in_world_n[:, :, 2].sum(axis=1).mean() / SOFT.gravity_m_s2
    assert abs(mass_from_force - model.body_mass_kg) < 0.005 * model.body_mass_kg


def test_the_walk_is_planned_and_simulated_with_one_contact_model(tmp_path, no_figures):
    params = SimParams(contact=SOFT)
    result = experiment_1(steps=4, params=params, out=tmp_path / "walk")
    assert result.extra["plan"].contact is params.contact
    assert result.extra["plan"].parameters["gravity_m_s2"] == SOFT.gravity_m_s2  # the pattern's g is the world's
    config = json.loads((tmp_path / "walk" / "config.json").read_text())
    assert config["sim"]["contact"] == SOFT.to_dict()
    assert result.log.gravity_m_s2 == SOFT.gravity_m_s2  # and the analysis reads it from the log
