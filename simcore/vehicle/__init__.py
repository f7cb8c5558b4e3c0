"""Rail vehicle models: the 31-DOF four-axle car of paper 2.1, creep forces, train layout, axle
layout and loads of the simple trains, the sprung mass."""
