//! shearcell-analysis: pure math over recorded runs (cycles, Φ_n, X_n, C, ⟨δ⟩, spectra, D_n, A,
//! power-law fits). Not yet built: see the analysis issue.
