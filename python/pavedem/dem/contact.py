"""Contact properties of a material pair, validated up front (PFC linear / rrlinear; LAMMPS damping option)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class ContactModel(BaseModel):
    """Linear contact law of one material pair.

    Give the stiffnesses either directly (``kn``, ``ks`` [N/m]) or by PFC's deformability method
    (``emod`` [Pa], ``kratio`` = kn/ks): particle-particle k_n = 2 min(R1, R2) t E / (R1 + R2), particle-wall
    k_n = 2 t E. Dashpots either by critical damping ratios (``damping_n``, ``damping_s``: c = 2 beta sqrt(m k))
    or mass-proportional rates (``gamma_n``, ``gamma_t`` [1/s]: c = m_eff gamma, LAMMPS gran/hooke/history).

    Attributes
    ----------
    friction : float
        Coulomb coefficient mu.
    rolling_friction : float
        PFC rrlinear coefficient mu_r (k_r = k_s Rbar^2, |M| <= mu_r Rbar F_n); 0 = off.
    no_tension : bool
        Clip the total normal force at zero (PFC dp_mode 1).
    slip_cut : bool
        Switch the shear dashpot off while a contact slides (PFC dp_mode 2, or 3 with ``no_tension``), so the
        sliding force is exactly mu F_n; default True. Ignored with ``gamma_n`` (LAMMPS law).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kn: float | None = Field(None, gt=0, description="normal stiffness [N/m]")
    ks: float | None = Field(None, ge=0, description="shear stiffness [N/m]")
    emod: float | None = Field(None, gt=0, description="effective modulus [Pa]")
    kratio: float | None = Field(None, gt=0, description="kn / ks")
    damping_n: float = Field(0.0, ge=0, lt=1, description="normal critical damping ratio")
    damping_s: float = Field(0.0, ge=0, lt=1, description="shear critical damping ratio")
    gamma_n: float | None = Field(None, ge=0, description="mass-proportional normal damping [1/s]")
    gamma_t: float = Field(0.0, ge=0, description="mass-proportional shear damping [1/s]")
    friction: float = Field(0.0, ge=0)
    rolling_friction: float = Field(0.0, ge=0)
    no_tension: bool = False
    slip_cut: bool = True

    @model_validator(mode="after")
    def _one_stiffness(self) -> ContactModel:
        direct = self.kn is not None
        deform = self.emod is not None
        if direct == deform:
            raise ValueError("give either kn (and ks) or emod (and kratio), not both and not neither")
        if direct and self.ks is None:
            raise ValueError("kn given without ks: give the shear stiffness ks [N/m] too")
        if deform and self.kratio is None:
            raise ValueError("emod given without kratio: give the stiffness ratio kn/ks too")
        if self.gamma_n is not None and (self.damping_n or self.damping_s):
            raise ValueError("give critical damping ratios or gamma_n/gamma_t, not both")
        return self

    @classmethod
    def paper_table1(cls, pair: str = "aggregate-aggregate", rolling_friction: float = 0.0) -> ContactModel:
        """The paper's Table 1: E = 55 GPa, kratio 2.0, damping ratio 0.2, friction 0.7 (0.5 at boundaries)."""
        friction = {"aggregate-aggregate": 0.7, "aggregate-wall": 0.5}[pair]
        return cls(
            emod=55e9, kratio=2.0, damping_n=0.2, damping_s=0.2, friction=friction, rolling_friction=rolling_friction
        )

    def core_args(self) -> tuple:
        if self.kn is not None:
            assert self.ks is not None  # _one_stiffness: kn comes with ks
            stiff = ("direct", float(self.kn), float(self.ks))
        else:
            assert self.emod is not None and self.kratio is not None  # _one_stiffness: else emod and kratio
            stiff = ("deformability", float(self.emod), float(self.kratio))
        if self.gamma_n is not None:
            damp = ("mass", float(self.gamma_n), float(self.gamma_t))
        else:
            damp = ("critical", float(self.damping_n), float(self.damping_s))
        return (
            *stiff,
            *damp,
            float(self.friction),
            float(self.rolling_friction),
            bool(self.no_tension),
            bool(self.slip_cut),
        )
