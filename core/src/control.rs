//! Camera-frame controllers (Appendix "Previous Works").
