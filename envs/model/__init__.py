"""The object model: ObjectSpec, families and catalogues, the lattice, its rigidity and static
mechanics."""
