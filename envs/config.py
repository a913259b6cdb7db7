"""The one validated schema for a target-defense environment.

Every field has a default from SPEC (paper protocol). The same model is used by the array
core, the PettingZoo adapter and the training / league configs, so a bad value is rejected
once, with a message that names it.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, field_validator, model_validator

ACTION_DT = 0.2  # seconds between decisions
HORIZON_S = {"paper": 60.0, "release": 80.0}
# Numbers are strict, as the league's are: true is not taken for 1, nor "2.0" for 2.0. Each field
# says so itself (not the model), so that a YAML or JSON list still makes an agility range.
StrictNumber = Annotated[float, Strict()]


class EnvConfig(BaseModel):
    """Keyword configuration of `TargetDefenseEnv` and of the batched core."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    n_defenders: int = Field(3, strict=True, ge=1, le=64, description="Team size n (any n >= 1).")
    agility: StrictNumber | tuple[StrictNumber, StrictNumber] = Field(
        2.0,
        description="Attacker/defender thrust ratio L_agi: a number, or [low, high] sampled "
        "uniformly per episode.",
    )
    protocol: Literal["paper", "release"] = Field(
        "paper",
        description="paper: 60 s horizon. release: 80 s horizon and the extra rule that the "
        "attacker wins once it is closer to the target than every defender.",
    )
    boids_form: Literal["release", "paper"] = Field(
        "release", description="Boids force equations: the authors' release (default) or eqs. 9-12."
    )
    horizon_s: float | None = Field(
        None, strict=True, gt=0, description="Episode length in seconds; default from the protocol (60 / 80)."
    )
    obs_noise_distance: float = Field(
        0.0, strict=True, ge=0, description="Std (m) of Gaussian noise on the distances of s_AT."
    )
    obs_noise_bearing: float = Field(
        0.0, strict=True, ge=0, description="Std (rad) of Gaussian noise on the bearings of s_AT."
    )
    current_std_xy: float = Field(0.2, strict=True, ge=0, description="Std (m/s) of the random current.")
    current_std_yaw: float = Field(0.02, strict=True, ge=0, description="Std (rad/s) of the yaw current.")
    apf_noise: float = Field(0.3, strict=True, ge=0, description="Std of the APF attacker's force noise.")
    formation_reward: bool = Field(True, strict=True, description="Include r_form in the defender reward.")
    attacker_range_weight: float = Field(
        0.1, strict=True, ge=0, le=1, description="Weight of the attacker's range penalty -w |x_A| per step "
        "(release: 0.1). At 0.1 it outweighs the -100 of a capture in 76% of the states APF "
        "visits, so being captured pays (benchmarks/reward_scale.py --side attacker).")

    @field_validator("agility")
    @classmethod
    def _positive_agility(cls, value: float | tuple[float, float]):
        low, high = (value, value) if isinstance(value, float | int) else value
        if not (0 < low <= high):
            raise ValueError(f"agility must be > 0 and low <= high, got {value!r}")
        return value

    @model_validator(mode="after")
    def _horizon_fits_a_step(self):
        if self.horizon_s is not None and self.horizon_s < ACTION_DT:
            raise ValueError(f"horizon_s={self.horizon_s} is shorter than one action ({ACTION_DT} s)")
        return self

    @property
    def agility_range(self) -> tuple[float, float]:
        if isinstance(self.agility, tuple):
            return float(self.agility[0]), float(self.agility[1])
        return float(self.agility), float(self.agility)

    @property
    def horizon_steps(self) -> int:
        seconds = self.horizon_s if self.horizon_s is not None else HORIZON_S[self.protocol]
        return int(round(seconds / ACTION_DT))

    @property
    def n_boats(self) -> int:
        """Defenders first, the attacker last."""
        return self.n_defenders + 1
