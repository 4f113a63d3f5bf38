"""Pictures and reports: Fig. 8 cone projections, Fig. 9 scene, motion plots, jamming diagram, HTML report."""
