"""The paper's Kelvin particle system (section IV, Reznik–Laugier) on the two-palm rig, batched.

Model
-----
* Particles of mass m on the lattice; every spring s = (i, j) pulls particle i with
  ``u_ij = [k (|d| - l0) + mu (v_rel . d_hat)] d_hat``, d = x_j - x_i, v_rel = v_j - v_i
  (the paper's force with its damping term read as the relative speed along the spring).
  Gravity ``gravity_m_s2`` pulls every particle along -z.
* Ground z = 0 and two rigid flat palms normal to x (palm 0 faces +x from the -x side,
  palm 1 faces -x from the +x side; infinite in y and z). Each is a penalty contact:
  normal force ``N = max(0, k_c delta + c_n delta_dot)`` for a penetration delta > 0, and
  regularized Coulomb friction by a tangential **stick spring**: at first contact an anchor
  is laid at the particle; the tangential force is ``-k_t e - c_t v_t`` with e the offset
  from the anchor, capped at ``friction * N``; above the cap the anchor is dragged along so
  the spring sits on the cone (slip). Below the cap the particle sticks, so a static squeeze
  reproduces :func:`softgrasp.envs.model.stiffness.static_stiffness_n_per_m` with penalty plates,
  and a lift is carried without creep. Palm friction is ``spec.friction``; the ground's is
  ``ParticleSettings.ground_friction`` (default: the same).
* Palms are kinematic along z: both ride on the lift, whose height follows
  :func:`softgrasp.envs.physics.base.lift_profile` after :meth:`ParticleBackend.lift_to`.
  Along x, displacement mode moves each palm toward its target at half the commanded gap
  rate, then holds it; force mode gives each palm a virtual mass M and damping c driven by
  ``F_cmd - F_contact`` (``M a = F_cmd - F_contact - c v``), so at rest the contact force
  equals the command. M = ``palm_mass_ratio`` x object mass (heavier than any face layer,
  so the palm is no stiffer a mode than a particle on its contact spring); c damps the palm
  on the estimated object stiffness 2 k n_face with ratio ``palm_damping_ratio``.
* Sensed palm force: the sum of contact normal forces on that palm, low-pass filtered
  (first order, time constant ``force_filter_tau_s``, :func:`base.filter_coefficient`; 0
  reads it raw). The penalty contact rings at the contact frequency, far above anything
  the procedures resolve. The ground force is the ground's normal sum, filtered the same.
* Time step and contact stiffness both follow from k and m (``settings.py``).
* Integrators: ``"symplectic"`` (default; v then x) and ``"explicit"`` (the paper's update:
  x with the old v, then v). Explicit Euler multiplies each mode's amplitude by
  sqrt(1 + (omega dt)^2) per step, so it blows up an undamped lattice within about a
  hundred steps (docs/measurements.md, 'Particle integrators'); it is kept for comparison
  with the paper and is usable only on strongly damped objects.

The whole step runs in one numba kernel, ``kernel.py``, many steps per call.
"""
