//! The tawdi teaching demo: an eframe app that runs every method of the
//! paper live on both tasks, on the web (trunk, `www/index.html`) and
//! natively (`cargo run -p tawdi-app`). The two entry points in `main.rs`
//! only build start-up options and call [`TawdiApp::new`].

pub mod app;
pub mod examples;
pub mod files;
pub mod frame_stats;
pub mod hash;
pub mod human;
pub mod lesson;
pub mod notice;
pub mod platform;
pub mod plots;
pub mod remote;
pub mod results_view;
pub mod runner;
pub mod settings;
pub mod tasks;
pub mod teaching;
pub mod workers;

pub use app::TawdiApp;
