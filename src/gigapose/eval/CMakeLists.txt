# Layer 'eval': see docs/ARCHITECTURE.md.
