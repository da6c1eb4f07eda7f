"""The virtual lab: a physics world and instrument emulators on real ptys (see ``lab``)."""
