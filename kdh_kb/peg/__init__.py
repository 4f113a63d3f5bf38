"""The peg-in-hole force simulator of section 7: the quasi-static insertion model and its jamming diagram."""
