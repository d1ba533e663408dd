"""The registered Gymnasium envs and what they stand on: the object model (``model``), the
physics backends (``physics``), the two-palm rig's procedures (``rig``), the envs themselves
(``squeeze_lift``, ``grip_force``, ``reward``, ``vector``) and oracle labels (``labels``).

Importing it registers the ids (``softgrasp.registration``: ``SoftGrasp/SqueezeLift-v2``
and ``SoftGrasp/GripForce-v0`` on PyBullet, ``...Particles-...`` beside them, and the
earlier versions) and limits BLAS to one thread in this process
(``softgrasp.envs.util.blas``). ``gymnasium.make_vec(ENV_ID, num_envs=N)`` gives a vector env
with SAME_STEP autoreset (``softgrasp.envs.vector``): every step of a one-step episode is a
grasp.
"""

import numpy  # noqa: F401 - loads numpy's BLAS, so that pin_blas_threads reaches it
import scipy.linalg  # noqa: F401 - and scipy's

from softgrasp.envs.util.blas import pin_blas_threads
from softgrasp.registration import (
    CURRENT_IDS,
    ENV_ID,
    ENV_ID_V1,
    ENV_ID_V2,
    GRIP_ENV_ID,
    GRIP_MAX_EPISODE_STEPS,
    GRIP_PARTICLES_ID,
    PARTICLES_ID,
    V1_KWARGS,
    register_envs,
)

# One BLAS thread (SOFTGRASP_BLAS_THREADS): no spinning threads on the other cores, and the
# same last digits on any core count (softgrasp.envs.util.blas).
pin_blas_threads()
register_envs()

__all__ = ["CURRENT_IDS", "ENV_ID", "ENV_ID_V1", "ENV_ID_V2", "GRIP_ENV_ID",
           "GRIP_MAX_EPISODE_STEPS", "GRIP_PARTICLES_ID", "PARTICLES_ID", "V1_KWARGS"]
