# Layer 'estimators': see docs/ARCHITECTURE.md.
