"""softgrasp environments: ``import envs`` registers ``SoftGrasp/SqueezeLift-v0``, its
``-v1`` (the force cost relative to the object's Coulomb force) and
``SoftGrasp/GripForce-v0`` (multi-step grip-force regulation, ``envs/grip_force.py``).

``gymnasium.make_vec(ENV_ID, num_envs=N)`` gives a vector env with SAME_STEP autoreset
(``envs/vector.py``): every step of a one-step episode is a grasp.

Importing it limits BLAS to one thread in this process (``envs/blas.py``).
"""

import numpy  # noqa: F401 - loads numpy's BLAS, so that pin_blas_threads reaches it
import scipy.linalg  # noqa: F401 - and scipy's
from gymnasium.envs.registration import register, registry

from envs.blas import pin_blas_threads

# One BLAS thread (SOFTGRASP_BLAS_THREADS): no spinning threads on the other cores, and the
# same last digits on any core count (envs/blas.py).
pin_blas_threads()

ENV_ID = "SoftGrasp/SqueezeLift-v0"
ENV_ID_V1 = "SoftGrasp/SqueezeLift-v1"
V1_KWARGS = {"force_reference": "coulomb", "force_cost": 1.0}
"""v1's reward: the force cost relative to the object's Coulomb force (``envs/squeeze_lift.py``)."""
GRIP_ENV_ID = "SoftGrasp/GripForce-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="envs.squeeze_lift:SqueezeLiftEnv", max_episode_steps=1,
             vector_entry_point="envs.vector:make_vector_env")

if ENV_ID_V1 not in registry:
    register(id=ENV_ID_V1, entry_point="envs.squeeze_lift:SqueezeLiftEnv", max_episode_steps=1,
             vector_entry_point="envs.vector:make_vector_env", kwargs=dict(V1_KWARGS))

if GRIP_ENV_ID not in registry:  # truncates itself at the end of its schedule
    register(id=GRIP_ENV_ID, entry_point="envs.grip_force:GripForceEnv")

__all__ = ["ENV_ID", "ENV_ID_V1", "GRIP_ENV_ID", "V1_KWARGS"]
