"""The optional C accelerator of the GRIP+++ inference pass: native (build and load), layout
(the checked C interface), stacked (weights and the C call), scene (features in C), allocator."""
