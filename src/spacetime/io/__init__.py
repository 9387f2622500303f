"""Reading and writing: scene files, motion files, reports. Consumes Problem and Motion only."""
