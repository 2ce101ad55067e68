//! # autoreach-learn
//!
//! Online locally weighted regression for robot learning: RFWR (Schaal &
//! Atkeson 1998) and LWPR (Vijayakumar, D'Souza & Schaal 2005).
