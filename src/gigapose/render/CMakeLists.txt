# Layer 'render': see docs/ARCHITECTURE.md.
