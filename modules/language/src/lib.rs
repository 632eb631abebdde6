//! The tactile language: the DFA file, its interpreter and the four input modes.
