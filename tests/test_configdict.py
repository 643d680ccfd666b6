"""The configurations' one numeric-field check (pocketnav.configdict.ConfigDict.check_numbers):
a JSON string or boolean is not a number in any of them (EkfConfig and TcEkfConfig used to keep
``"0.5"`` as given, and a track then failed inside numba's typing), and each field's rule is
applied with a message naming the class, the field and the value."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.fusion.config import EkfConfig, FusionConfig, TcEkfConfig
from pocketnav.fusion.particle import ParticleConfig
from pocketnav.imu.attitude import AttitudeConfig
from pocketnav.imu.config import ImuConfig, StepModel

CONFIGS = [(EkfConfig, "q_xy_m2ps"), (TcEkfConfig, "q_xy_m2ps"), (AttitudeConfig, "bias_tau_s"),
           (ImuConfig, "min_cycle_s"), (ParticleConfig, "sig_len_rel")]


@pytest.mark.parametrize(("cls", "name"), CONFIGS)
@pytest.mark.parametrize("bad", ["0.5", True, None, float("nan"), float("inf"), [1.0]])
def test_a_number_field_takes_numbers_only(cls: type, name: str, bad: object) -> None:
    with pytest.raises(ConfigError, match=rf"^{cls.__name__}\.{name}: expected a finite"):
        cls(**{name: bad})


@pytest.mark.parametrize(("cls", "name", "value", "words"), [
    (EkfConfig, "r_xy_m2", 0.0, "positive"),  # a variance of a measurement: > 0
    (EkfConfig, "q_xy_m2ps", -1.0, "non-negative"),
    (TcEkfConfig, "range_k", 0, "positive"),
    (TcEkfConfig, "huber_c", -0.5, "non-negative"),
    (AttitudeConfig, "alpha", 0.0, "positive"),
    (ImuConfig, "lever_arm_m", -0.1, "non-negative"),
])
def test_each_field_has_its_rule(cls: type, name: str, value: float, words: str) -> None:
    with pytest.raises(ConfigError, match=rf"{cls.__name__}\.{name}: expected a finite {words} "
                                          rf"number, got {value!r}"):
        cls(**{name: value})


@pytest.mark.parametrize(("kw", "words"), [
    ({"n_particles": 0}, "a positive integer"), ({"n_particles": 1000.0}, "a positive integer"),
    ({"seed": -1}, "an integer >= 0"), ({"outlier_eps": 0.0}, r"a number in \(0, 1\]"),
    ({"off_walkable_p": 1.5}, r"a number in \[0, 1\]"), ({"range_k": 0.0}, "a finite positive"),
])
def test_the_particle_filters_counts_shares_and_probabilities(kw: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=rf"ParticleConfig\.{next(iter(kw))}: expected {words}"):
        ParticleConfig(**kw)


def test_the_rules_keep_what_was_valid() -> None:
    assert EkfConfig(gate_chi2=0, q_xy_m2ps=1).gate_chi2 == 0  # ints are numbers; 0 is >= 0
    assert TcEkfConfig(huber_c=0.0).huber_c == 0.0
    assert AttitudeConfig(kappa=-1.0).kappa == -1.0  # any finite number
    assert ImuConfig(lever_arm_m="auto").lever_arm_m == "auto"
    assert ParticleConfig(n_particles=np.int64(500), seed=np.int64(3)).n_particles == 500
    assert EkfConfig(q_xy_m2ps=np.float64(0.5)).q_xy_m2ps == 0.5  # numpy's numbers are numbers
    assert ImuConfig(step_harmonic_min_corr=-0.5).step_harmonic_min_corr == -0.5
    with pytest.raises(ConfigError, match=r"step_harmonic_min_corr: expected a number in \[-1, 1\]"):
        ImuConfig(step_harmonic_min_corr=1.5)
    with pytest.raises(ConfigError, match="lever_arm_m: expected a non-negative number or 'auto'"):
        ImuConfig(lever_arm_m="fixed")


def test_a_fusion_block_with_a_quoted_number_names_the_field() -> None:
    """What ``--ekf-config`` and a model file's ``fusion`` block are read with."""
    with pytest.raises(ConfigError, match=r"EkfConfig\.q_xy_m2ps: expected a finite "
                                          r"non-negative number, got '0.5'"):
        FusionConfig.from_dict({"ekf": {"q_xy_m2ps": "0.5"}})
    with pytest.raises(ConfigError, match=r"TcEkfConfig\.gate_chi2: .* got True"):
        FusionConfig.from_dict({"ekf_tc": {"gate_chi2": True}})


@pytest.mark.parametrize("bad", [True, "0.2", float("nan")])
def test_a_step_model_file_takes_numbers_only(bad: object) -> None:
    """``--steps`` files (``calibrate-steps``' output, or the user's own)."""
    with pytest.raises(ConfigError, match=r"StepModel\.b_m: expected a finite number"):
        StepModel.from_dict({"a_m_per_rad": 0.75, "b_m": bad})
