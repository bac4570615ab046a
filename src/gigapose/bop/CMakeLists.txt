# Layer 'bop': see docs/ARCHITECTURE.md.
