"""A second model of the scale paper's physics, written apart from ``simulator/`` (issue 20).

Test and benchmark equipment, not product: a detector tested only on the simulator that made
its library has not been tested. This package shares no code with ``simulator/`` for the
physics (its only import of it is the station's *sensor* model, in :mod:`.recording`); it reads
the same Appendix A values and makes every modelling choice differently, so that the
detector's figures on its passes measure how much they depend on the project's model.

=================  ==========================================  =================================
                   the project's simulator                     this model
=================  ==========================================  =================================
contact            distributed Winkler line contact, ≥ 1000    one Hertz spring F = C_H·δ^{3/2}
                   quadratic elements, damping, friction, slip  (no damping, no friction)
C_H                exact Hertz (elliptic integrals)            Johnson's approximation (eq 4.36+)
defect input       radius R(θ) under every contact point        wheel-centre trajectory of the
                                                               rigid wheel (rolling circle)
vehicle            four masses in a chain (Table A1)           unsprung 750 kg + primary 6.5
                                                               MN/m, 50 kN·s/m + sprung Q/g − m_u
rail               Euler–Bernoulli/Timoshenko Hermite FE,      sine series (Rayleigh–Ritz), six
                   10 per bay                                  terms per bay, simply supported
roadbed            three masses per sleeper, shear springs     one ballast mass per sleeper (the
                                                               chain reduced on its static shape)
reduction          modal (fast path) / none                     complex modes ≤ 6 kHz + residual
                                                               static flexibility
integration        Newmark β = 1/4 + Newton–Raphson            exponential integrator (exact
                                                               per mode, first-order hold),
                                                               scalar Newton on Hertz's law
several wheels     bogies coupled in one run, superposed       every wheel alone, superposed
=================  ==========================================  =================================

Why these choices (each is a published, validated alternative):

- Hertz spring on the wheel-centre trajectory: Pieringer, Kropp & Nielsen (2014), "The
  influence of contact modelling on simulated wheel/rail interaction due to wheel flats",
  Wear (2014; Chalmers research.chalmers.se/publication/197497), found the Hertzian spring fed
  by the rolling-circle trajectory close to their 3D non-Hertzian model for flats (slightly
  above it in peak force); Steenbergen, "The role of the contact geometry in wheel–rail impact
  due to wheel flats: Part II", Vehicle Syst. Dyn. (2008), for the trajectories of flats.
  C_H: Johnson (1985), *Contact Mechanics*, §4.2.
- Modal rail on discrete supports: Nielsen & Igeland (1995), J. Sound Vib. 187, 825–839
  (doi:10.1006/jsvi.1995.0566); Knothe & Grassie (1993), Vehicle Syst. Dyn. 22, 209–262 (the
  sleeper bay and pinned–pinned behaviour it must resolve: six terms per bay resolve the
  discrete supports, static deflection within 0.3 % of Hetényi's). The roadbed as one mass
  between two spring-dashpots per sleeper is Zhai's (Zhai & Sun 1994, Vehicle Syst. Dyn. 23
  suppl., 603–615); without the mass (one spring-dashpot, tried first) the pads rang unlike the
  paper's roadbed after a strike (docs/detector.md, "The second model").
- Complex modes for non-proportional damping: Foss (1958), J. Appl. Mech. 25, 361–364; the
  truncated modes kept statically (mode-acceleration / residual flexibility: Craig & Kurdila
  2006, *Fundamentals of Structural Dynamics*, ch. 15), so statics are exact.
- Exponential integration: Hochbruck & Ostermann (2010), Acta Numerica 19, 209–286; the
  first-order hold of the matrix exponential: van Loan (1978), IEEE TAC 23, 395–404.

Modules: :mod:`.params` (Appendix A values), :mod:`.hertz`, :mod:`.profile` (scales, fresh and
worn flats, the trajectory), :mod:`.track`, :mod:`.kernel` (numba), :mod:`.wheel` (one wheel),
:mod:`.station` (a train over the zone), :mod:`.recording` (sensor effects, ``Pass``, MCAP,
truth JSON), :mod:`.testset` (the ≥ 200-wheel set), :mod:`.figures` (issue 20's figures),
:mod:`.validate` (the validation figures of docs/detector.md, "The second model").
"""

from .params import ContactParams, TrackParams, VehicleParams
from .profile import Defect

__all__ = ["ContactParams", "Defect", "TrackParams", "VehicleParams"]
