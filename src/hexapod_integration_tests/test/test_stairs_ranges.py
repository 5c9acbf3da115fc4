"""The stairs evaluation's randomised robots stay inside training's randomisation."""

from hexapod_bringup.stairs import SEED_RANGES
from training.config import RandomizationConfig

#: stairs parameter -> training range name (scales compare directly; absolute values too).
TRAINING_NAME = {'foot_friction': 'contact_friction', 'motor_strength': 'motor_strength',
                 'joint_friction_scale': 'joint_friction', 'damping_scale': 'damping',
                 'armature_scale': 'armature', 'base_mass_delta': 'base_mass_delta'}


def test_every_physical_seed_range_is_inside_the_training_range() -> None:
    training = RandomizationConfig()
    for name, train_name in TRAINING_NAME.items():
        lo, hi = SEED_RANGES[name]
        t_lo, t_hi = getattr(training, train_name)
        assert t_lo <= lo < hi <= t_hi, (name, (lo, hi), (t_lo, t_hi))
