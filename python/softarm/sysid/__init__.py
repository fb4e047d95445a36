"""Black-box linear state-space identification (PO-MOESP subspace + output-error PEM)."""
