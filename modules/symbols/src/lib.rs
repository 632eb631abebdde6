//! Handwriting and gesture recognition: template matching of single- and multi-stroke input.
