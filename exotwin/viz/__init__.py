"""Views of recordings. `exotwin.viz.rerun_view` is the only module that imports rerun-sdk."""
