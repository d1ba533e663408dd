"""The registered env ids and their Gymnasium registration (entry points as strings: nothing
of the envs is imported until ``gym.make``)."""

from __future__ import annotations

ENV_ID = "SoftGrasp/SqueezeLift-v0"
ENV_ID_V1 = "SoftGrasp/SqueezeLift-v1"
V1_KWARGS = {"force_reference": "coulomb", "force_cost": 1.0}
"""v1's reward: the force cost relative to the object's Coulomb force
(``softgrasp.envs.squeeze_lift``)."""
GRIP_ENV_ID = "SoftGrasp/GripForce-v0"

_SQUEEZE_LIFT = "softgrasp.envs.squeeze_lift:SqueezeLiftEnv"
_VECTOR = "softgrasp.envs.vector:make_vector_env"


def register_envs() -> None:
    """Register every softgrasp id that is not registered yet (safe to call twice)."""
    # Imported here, not at the top: importing gymnasium runs softgrasp's gymnasium hook,
    # which imports this module.
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=_SQUEEZE_LIFT, max_episode_steps=1,
                 vector_entry_point=_VECTOR)
    if ENV_ID_V1 not in registry:
        register(id=ENV_ID_V1, entry_point=_SQUEEZE_LIFT, max_episode_steps=1,
                 vector_entry_point=_VECTOR, kwargs=dict(V1_KWARGS))
    if GRIP_ENV_ID not in registry:  # truncates itself at the end of its schedule
        register(id=GRIP_ENV_ID, entry_point="softgrasp.envs.grip_force:GripForceEnv")
