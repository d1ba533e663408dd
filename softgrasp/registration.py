"""The registered env ids and their Gymnasium registration (entry points as strings: nothing
of the envs is imported until ``gym.make``).

| id | env | backend |
|---|---|---|
| ``SoftGrasp/SqueezeLift-v2`` | one grasp (or N), v1's reward, no TimeLimit | PyBullet |
| ``SoftGrasp/SqueezeLiftParticles-v2`` | the same | particles |
| ``SoftGrasp/GripForce-v0`` | grip-force control through lift, carry and hold | PyBullet |
| ``SoftGrasp/GripForceParticles-v0`` | the same | particles |
| ``SoftGrasp/SqueezeLift-v1``, ``-v0`` | earlier versions, kept runnable | PyBullet |
"""

from __future__ import annotations

ENV_ID = "SoftGrasp/SqueezeLift-v0"
ENV_ID_V1 = "SoftGrasp/SqueezeLift-v1"
ENV_ID_V2 = "SoftGrasp/SqueezeLift-v2"
PARTICLES_ID = "SoftGrasp/SqueezeLiftParticles-v2"
V1_KWARGS = {"force_reference": "coulomb", "force_cost": 1.0}
"""v1's reward, which v2 keeps: the force cost relative to the object's Coulomb force
(``softgrasp.envs.squeeze_lift``)."""
GRIP_ENV_ID = "SoftGrasp/GripForce-v0"
GRIP_PARTICLES_ID = "SoftGrasp/GripForceParticles-v0"
GRIP_MAX_EPISODE_STEPS = 100
"""The default GripSchedule's steps (the env also truncates itself at its schedule's end)."""
CURRENT_IDS = (ENV_ID_V2, PARTICLES_ID, GRIP_ENV_ID, GRIP_PARTICLES_ID)
"""The ids to use: the current version of each env on each backend."""
ID_TABLE = (
    (ENV_ID_V2, "PyBullet", "one grasp at the commanded force (or palm travel) on an object"
     " drawn and probed at reset, or `grasps_per_episode` N in a row"),
    (PARTICLES_ID, "particles", "the same, on the paper's particle system"),
    (GRIP_ENV_ID, "PyBullet", "20 ms of grip-force control through squeeze, lift, carry and"
     " hold; 100 steps"),
    (GRIP_PARTICLES_ID, "particles", "the same, on the paper's particle system"),
)
"""(id, backend, what one step is) of :data:`CURRENT_IDS`: the README's environment table."""
PARTICLES = {"backend": "particles"}

_SQUEEZE_LIFT = "softgrasp.envs.squeeze_lift:SqueezeLiftEnv"
_GRIP_FORCE = "softgrasp.envs.grip_force:GripForceEnv"
# v0 and v1 wrap each sub-env in their TimeLimit(1); v2 sub-envs end their own episodes.
_VECTOR = "softgrasp.envs.vector:make_vector_env"
_VECTOR_V2 = "softgrasp.envs.vector:make_vector_env_v2"


def register_envs() -> None:
    """Register every softgrasp id that is not registered yet (safe to call twice)."""
    # Imported here, not at the top: importing gymnasium runs softgrasp's gymnasium hook,
    # which imports this module.
    from gymnasium.envs.registration import register, registry

    table = [
        (ENV_ID, _SQUEEZE_LIFT, {}, 1, _VECTOR),
        (ENV_ID_V1, _SQUEEZE_LIFT, V1_KWARGS, 1, _VECTOR),
        (ENV_ID_V2, _SQUEEZE_LIFT, V1_KWARGS, None, _VECTOR_V2),
        (PARTICLES_ID, _SQUEEZE_LIFT, {**V1_KWARGS, **PARTICLES}, None, _VECTOR_V2),
        (GRIP_ENV_ID, _GRIP_FORCE, {}, GRIP_MAX_EPISODE_STEPS, None),
        (GRIP_PARTICLES_ID, _GRIP_FORCE, PARTICLES, GRIP_MAX_EPISODE_STEPS, None),
    ]
    for env_id, entry_point, kwargs, max_steps, vector in table:
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs),
                     max_episode_steps=max_steps, vector_entry_point=vector)
