//! Multi-process system tests: each starts real `mca` processes and checks what they print,
//! publish and leave behind. One module per capability; shared helpers in `util`.

mod util;
