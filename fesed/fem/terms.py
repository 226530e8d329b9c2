"""From a case to the terms of its fluid equations: what the scene names is what is solved.

``fluid_inertia`` (an effect) brings the BDF time derivative and, unless its ``convection``
is "none", the convection term; without it the fluid is (Brinkman-)Stokes. Porosity, its time
derivative and the momentum exchange come with two-way coupling (the ``coupled`` flag; the
DEM-CFD coupling sets it). Walls, periodicity, model and solver come from ``[domain]`` and
``[numerics]``.
"""

from fesed.fem.vans import FluidTerms


def inertia_effect(params, case):
    """The ``fluid_inertia`` effect builds nothing of its own: the fluid solver reads it."""
    return params


def fluid_terms(case, coupled=False):
    """The :class:`FluidTerms` of ``case``; ``coupled``: particles act on the fluid."""
    inertia = case.has("fluid_inertia")
    p = case.effect("fluid_inertia") if inertia else None
    n = case.numerics
    return FluidTerms(
        density=case.fluid.density, viscosity=case.fluid.viscosity, model=n.fluid_model,
        inertia=inertia, bdf_order=n.bdf_order,
        convection=case.fluid_convection,
        picard_iterations=p.picard_iterations if inertia else 1,
        picard_tol=p.picard_tol if inertia else 1e-8,
        porosity=coupled, porosity_source=coupled, exchange=coupled,
        porosity_flux=coupled and n.porosity_scheme == "cell",
        top=case.domain.top, bottom=case.domain.bottom, periodic=tuple(case.domain.periodic))


def solver_settings(case):
    """(solver name, PETSc options) for :class:`fesed.fem.vans.VANSSolver` from ``[numerics]``."""
    return case.numerics.fluid_solver, dict(case.numerics.petsc)
