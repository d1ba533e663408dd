"""softgrasp environments: ``import envs`` registers ``SoftGrasp/SqueezeLift-v0``."""

from gymnasium.envs.registration import register, registry

ENV_ID = "SoftGrasp/SqueezeLift-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="envs.squeeze_lift:SqueezeLiftEnv", max_episode_steps=1)

__all__ = ["ENV_ID"]
