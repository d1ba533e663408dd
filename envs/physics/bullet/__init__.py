"""PyBullet backend: a mass-spring soft body squeezed by a two-palm rig (batch size 1).

The object is the lattice's tetrahedral VTK export loaded as a Bullet mass-spring soft body
in a deformable world; the rig is a fixed-base multibody with a stiff lift joint along z and
two flat palms on prismatic joints along x. ``world.py`` builds both (with the
parameter mapping ObjectSpec -> Bullet) and bounds the step; ``control.py`` drives
the joints.

Sensing: palm forces are the sums of getContactPoints(palm, soft) normal forces per palm,
low-pass filtered (first order, ``force_filter_tau_s``, :func:`base.filter_coefficient`);
the ground force likewise from ground-soft contacts (``ground_filter_tau_s``), and reset()
reports the mean over the second half of its settle (docs/measurements.md, 'Bullet
sensing').

Contact quirks: Bullet stops a palm one collision margin short of the nodes, so the backend
reports, and takes commands in, effective faces moved inward by the margin (the gap at
first touch is the object's width, base.py). Bullet also resolves the soft contact after
the joint motors: a position-controlled palm gives about F dt^2 / m_palm per step, and a
touching palm leaves each step with an outward velocity that the motor cancels on the next
(see ``squeeze_force``).
"""
