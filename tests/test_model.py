"""Body specification and URDF: masses per preset, mirror symmetry, generator in sync."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, PRESETS, joint_axis, preset, urdf_text
from gaitlab.model.urdf import RIG_CARRIAGE_MASS_KG, SPHERE_MASS_KG
from gaitlab.model.dynamics import BodyModel

# Appendix (smiData.Solid(i).mass): one leg's seven segments, trunk 80 kg.
APPENDIX_LEG_KG = 0.711403419 + 3.20589605 + 1.42418451 + 0.229409362 + 0.140240991 + 0.0268915582 + 2.65323746


def _urdf_masses(text: str) -> dict[str, float]:
    root = ET.fromstring(text)
    return {link.get("name"): float(link.find("inertial/mass").get("value")) for link in root.findall("link")}


@pytest.mark.parametrize("name, expected_kg", [
    ("wilson", 80 + 2 * APPENDIX_LEG_KG),
    ("wilson-appendix", 80 + APPENDIX_LEG_KG + (APPENDIX_LEG_KG - 0.711403419 - 3.20589605 + 20.0)),
    ("anthropometric", 75.0),
])
def test_total_mass_per_preset(name, expected_kg):
    spec = preset(name)
    assert spec.total_mass_kg() == pytest.approx(expected_kg, rel=1e-9)
    masses = _urdf_masses(urdf_text(spec))
    n_spheres = 2 * len(spec.spheres)
    assert sum(masses.values()) == pytest.approx(expected_kg + n_spheres * SPHERE_MASS_KG, rel=1e-9)


def test_rig_adds_only_the_carriage():
    spec = preset("wilson")
    free, rig = _urdf_masses(urdf_text(spec)), _urdf_masses(urdf_text(spec, rig=True))
    assert sum(rig.values()) - sum(free.values()) == pytest.approx(3 * RIG_CARRIAGE_MASS_KG, abs=1e-12)


def _subject_spec(tmp_path):
    from gaitlab.model.osim import read_subject
    from synthetic_osim import write_osim
    return read_subject(write_osim(tmp_path / "subject.osim")).spec


@pytest.mark.parametrize("name", ["wilson", "anthropometric", "osim"])
def test_urdf_mirrored_about_sagittal_plane(name, tmp_path):
    """Every right joint is the left one with y negated; roll and yaw axes mirrored (a subject body read from a
    symmetric OpenSim model too: its links' CoMs and inertia products mirrored as well)."""
    spec = _subject_spec(tmp_path) if name == "osim" else preset(name)
    root = ET.fromstring(urdf_text(spec))
    joints = {j.get("name"): j for j in root.findall("joint")}
    masses = _urdf_masses(urdf_text(spec))
    links = {link.get("name"): link.find("inertial") for link in root.findall("link")}
    lefts = [n for n in joints if n.startswith("l_")]
    assert len(lefts) == 7 + 8  # 7 revolute + 8 sphere mounts
    for ln in lefts:
        lj, rj = joints[ln], joints["r_" + ln[2:]]
        lxyz = np.array(lj.find("origin").get("xyz").split(), float)
        rxyz = np.array(rj.find("origin").get("xyz").split(), float)
        np.testing.assert_allclose(rxyz, lxyz * [1, -1, 1], atol=1e-12)
        if lj.get("type") == "revolute":
            la = np.array(lj.find("axis").get("xyz").split(), float)
            ra = np.array(rj.find("axis").get("xyz").split(), float)
            np.testing.assert_allclose(ra, la * [-1, 1, -1], atol=1e-12)
        assert masses[lj.find("child").get("link")] == masses[rj.find("child").get("link")]
        li, ri = links[lj.find("child").get("link")], links[rj.find("child").get("link")]
        np.testing.assert_allclose(np.array(ri.find("origin").get("xyz").split(), float),
                                   np.array(li.find("origin").get("xyz").split(), float) * [1, -1, 1], atol=1e-12)
        mirror = {"ixx": 1, "iyy": 1, "izz": 1, "ixz": 1, "ixy": -1, "iyz": -1}  # y -> -y flips the y products
        for key, sign in mirror.items():
            assert float(ri.find("inertia").get(key)) == pytest.approx(sign * float(li.find("inertia").get(key)),
                                                                       abs=1e-12)


def test_wilson_appendix_is_asymmetric_where_the_appendix_is():
    masses = _urdf_masses(urdf_text(preset("wilson-appendix")))
    assert masses["r_foot"] == 10.0 and masses["r_toe_link"] == 10.0
    assert masses["l_foot"] == pytest.approx(3.20589605) and masses["l_toe_link"] == pytest.approx(0.711403419)


def test_clinical_signs_in_the_urdf_kinematics(urdf_dir):
    """Same clinical angle on both legs gives mirror-image feet; each sign moves the foot the documented way."""
    model = BodyModel(urdf_dir / "wilson.urdf", rig=False)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_leg = rng.uniform(-0.4, 0.4, 6)
        q_leg[3] = abs(q_leg[3])
        poses = model.link_poses_in_world(np.concatenate([q_leg, q_leg]))
        (pl, _), (pr, _) = poses["l_foot"], poses["r_foot"]
        np.testing.assert_allclose(pr, pl * [1, -1, 1], atol=1e-9)

    def ankle(joint, value):
        q = np.zeros(12)
        q[ACTUATED_JOINTS.index(joint)] = value
        return model.link_poses_in_world(q)[joint[:2] + "foot"][0]

    rest = ankle("l_knee", 0.0)
    assert ankle("l_hip_pitch", 0.3)[0] > rest[0] + 0.1  # hip flexion: foot forward
    assert ankle("l_knee", 0.5)[0] < rest[0] - 0.1  # knee flexion: foot backward
    assert ankle("l_hip_roll", 0.2)[1] < rest[1] - 0.1  # left adduction: foot toward the midline
    assert ankle("r_hip_roll", 0.2)[1] > -rest[1] + 0.1  # right adduction: toward the midline too


def test_axes_are_mirrored_per_side():
    for joint in ("hip_yaw", "hip_roll", "ankle_roll"):
        assert np.allclose(np.array(joint_axis("r", joint)), -np.array(joint_axis("l", joint)))
    for joint in ("hip_pitch", "knee", "ankle_pitch", "toe"):
        assert joint_axis("r", joint) == joint_axis("l", joint)


@pytest.mark.parametrize("rig, filename", [(False, "wilson.urdf"), (True, "wilson_rig.urdf")])
def test_committed_urdf_in_sync_with_generator(urdf_dir, rig, filename):
    committed = (urdf_dir / filename).read_text()
    assert committed == urdf_text(preset("wilson"), rig=rig), f"urdf/{filename} is stale: run `make urdf`"


def test_bad_presets_and_parameters_are_refused():
    with pytest.raises(InputError, match="unknown body preset"):
        preset("robby")
    with pytest.raises(InputError, match="height_m"):
        preset("anthropometric", height_m=-1.7)
    with pytest.raises(InputError, match="mass_kg"):
        preset("anthropometric", mass_kg=0.0)
    assert set(PRESETS) == {"wilson", "wilson-appendix", "anthropometric"}


def test_sphere_sites_are_where_the_urdf_puts_the_spheres(urdf_dir):
    """Each site's offset in its parent link is the sphere link's place in the URDF (pinocchio FK, 1e-12 m)."""
    from scipy.spatial.transform import Rotation

    from gaitlab.model.geometry import sphere_sites
    spec = preset("wilson")
    model = BodyModel(urdf_dir / "wilson.urdf", rig=False)
    sites = sphere_sites(spec)
    assert len(sites) == 2 * len(spec.spheres)
    rng = np.random.default_rng(11)
    q = np.concatenate([rng.uniform(-0.4, 0.4, 12), rng.uniform(0.0, 0.8, 2)])
    links = tuple(site.link for site in sites) + tuple({site.parent for site in sites})
    poses = model.link_poses_in_world(q, (0.1, -0.2, 0.9), links)
    for site in sites:
        position, quat = poses[site.parent]
        expected = position + Rotation.from_quat(quat).apply(site.offset_m)
        np.testing.assert_allclose(poses[site.link][0], expected, atol=1e-12)
        # medial is toward the midline: a sphere with medial_m > 0 sits nearer y = 0 than its foot's axis
        sphere = next(s for s in spec.spheres if s.name == site.name)
        assert site.offset_m[1] * (1 if site.side == "r" else -1) == pytest.approx(sphere.medial_m, abs=1e-15)
        assert site.radius_m == spec.sphere_radius_m


def test_lumped_link_inertials_are_the_urdf_bodies():
    """Foot and toe masses and CoMs with their spheres lumped in equal pinocchio's merged bodies (1e-12)."""
    from gaitlab.model.geometry import lumped_link_inertials
    import tempfile
    from pathlib import Path

    from gaitlab.model import write_urdf
    spec = preset("wilson-appendix")
    with tempfile.TemporaryDirectory() as tmp:
        path = write_urdf(spec, Path(tmp) / "wilson-appendix.urdf")
        model = BodyModel(path, rig=False)
        names = list(model.model.names)
        for side in ("l", "r"):
            masses, coms = lumped_link_inertials(spec, side)
            for k, joint in ((5, f"{side}_ankle_roll"), (6, f"{side}_toe"), (2, f"{side}_hip_pitch")):
                inertia = model.model.inertias[names.index(joint)]
                assert inertia.mass == pytest.approx(masses[k], abs=1e-12)
                np.testing.assert_allclose(inertia.lever, coms[k], atol=1e-12)
    assert lumped_link_inertials(spec, "r")[0][5] == pytest.approx(10.0 + 5 * SPHERE_MASS_KG, abs=1e-12)


def test_sole_landmarks_of_the_default_foot():
    from gaitlab.model.geometry import sole_landmarks
    spec = preset("wilson")
    g = sole_landmarks(spec)
    assert g.heel_x_m == pytest.approx(-0.040)  # the heel switch sphere
    assert g.met_x_m == pytest.approx((0.105 + 0.095) / 2)  # the metatarsal switches' mean
    assert g.toe_joint_x_m == pytest.approx(spec.foot_length_m - spec.heel_behind_ankle_m)
    assert g.tip_x_m == pytest.approx(g.toe_joint_x_m + spec.toe_length_m)
    assert g.toe_lever_m == pytest.approx((0.035 + 0.035 + 0.030) / 3)
    assert g.center_z_m == pytest.approx(-(spec.ankle_height_m - spec.sphere_radius_m))
    assert (g.n_foot, g.n_toe) == (5, 3)


def test_cached_urdfs_of_two_bodies_of_one_name_are_two_files(tmp_path, monkeypatch):
    """Two subjects' bodies share a name: side by side (a sweep's workers) each must load its own file."""
    from gaitlab.experiments.runner import urdf_for
    monkeypatch.chdir(tmp_path)
    from dataclasses import replace
    tall = preset("anthropometric", height_m=1.90, mass_kg=80.0)
    short = replace(preset("anthropometric", height_m=1.60, mass_kg=80.0), name=tall.name)  # e.g. two .osim "subject"s
    a, b = urdf_for(tall, rig=True), urdf_for(short, rig=True)
    assert a != b and a.read_text() == urdf_text(tall, True) and b.read_text() == urdf_text(short, True)
    assert urdf_for(tall, rig=True) == a  # the same body: the same file, not rewritten
    assert not list(tmp_path.glob(".gaitlab-cache/.*.tmp"))  # written whole, then renamed
