"""Feature layouts of mimic's dataset kinds, written once and shared by the sources that record
them, the importers that convert real data into them and the policies that read them."""
