"""squatsim: a MuJoCo model of standing up from a squat under a backward push (thesis ch. 5).

Importing the package registers every version of the env with Gymnasium
(:mod:`squatsim.envs.versions`): ``squatsim/SquatToStand-v0`` is the thesis's task as
printed, ``squatsim/SquatToStand-v1`` the well-posed task, ``-v2`` that task on the noisy body:
:data:`ENV_ID`, the default task (``gym.make(squatsim.ENV_ID)``).
"""

import warnings

from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.envs.vec_env import SquatVecEnv, make_vec_env
from squatsim.envs.versions import ENV_VERSIONS, LATEST, register_versions
from squatsim.physics.body import REFERENCE_BODY, BodyModel

ENV_ID = LATEST

register_versions()
# Gymnasium reads the highest version number as the newest and warns on gym.make(ENV_ID); v3
# and v4 are what-if variants of v2 (docs/deviations.md S24-S25), not its upgrades.
warnings.filterwarnings("ignore", message=f".*{ENV_ID} is out of date",
                        category=DeprecationWarning)

__all__ = [
    "ENV_ID", "ENV_VERSIONS", "REFERENCE_BODY", "BodyModel", "SquatToStandEnv", "SquatVecEnv",
    "make_vec_env",
]
