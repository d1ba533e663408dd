"""Objects beyond the paper's homogeneous, isotropic, linear elastic ones: regions of their
own material inside one object (a stone in a peach, a bottle's wall around its contents,
a layered sponge)."""
