//! Entry points: a native window, or the `<canvas>` of `www/index.html`.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> eframe::Result {
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default().with_inner_size([1400.0, 860.0]).with_title("tawdi"),
        ..Default::default()
    };
    eframe::run_native("tawdi", options, Box::new(|cc| Ok(Box::new(tawdi_app::TawdiApp::new(cc)))))
}

#[cfg(target_arch = "wasm32")]
fn main() {
    use eframe::wasm_bindgen::JsCast as _;

    // In a Web Worker (no window) the module only answers requests
    // (`tawdi_worker_answer`); the app starts on the page.
    if web_sys::window().is_none() {
        return;
    }
    eframe::WebLogger::init(log::LevelFilter::Info).ok();
    let options = eframe::WebOptions::default();
    wasm_bindgen_futures::spawn_local(async move {
        let Some(document) = web_sys::window().and_then(|w| w.document()) else { return };
        let Some(canvas) =
            document.get_element_by_id("the_canvas_id").and_then(|c| c.dyn_into::<web_sys::HtmlCanvasElement>().ok())
        else {
            log::error!("no <canvas id=\"the_canvas_id\">");
            return;
        };
        let runner = eframe::WebRunner::new();
        let result = runner.start(canvas, options, Box::new(|cc| Ok(Box::new(tawdi_app::TawdiApp::new(cc))))).await;
        let loading = document.get_element_by_id("loading_text");
        match result {
            Ok(()) => {
                if let Some(l) = loading {
                    l.remove();
                }
                watch_for_panics(runner);
            }
            Err(e) => {
                show_error(&document, &format!("The app failed to start: {e:?}"));
            }
        }
    });
}

/// A Web Worker's answer to one request of the run's pool
/// (`tawdi_app::workers`): the request's JSON in, the reply's out.
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen::prelude::wasm_bindgen]
pub fn tawdi_worker_answer(request: String) -> String {
    thread_local! {
        static WORKER: std::cell::RefCell<tawdi_app::workers::Worker> = Default::default();
    }
    WORKER.with(|w| w.borrow_mut().answer_json(&request))
}

/// Show a panic on the page (and in `#tawdi-status` for tests) instead of a frozen canvas.
#[cfg(target_arch = "wasm32")]
fn watch_for_panics(runner: eframe::WebRunner) {
    use eframe::wasm_bindgen::JsCast as _;
    use eframe::wasm_bindgen::prelude::Closure;

    let Some(window) = web_sys::window() else { return };
    let check = Closure::<dyn FnMut()>::new(move || {
        if let Some(summary) = runner.panic_summary()
            && let Some(document) = web_sys::window().and_then(|w| w.document())
            && document.get_element_by_id("tawdi-panic").is_none()
        {
            show_error(&document, &format!("The app crashed: {}", summary.message()));
        }
    });
    let _ = window.set_interval_with_callback_and_timeout_and_arguments_0(check.as_ref().unchecked_ref(), 500);
    check.forget();
}

#[cfg(target_arch = "wasm32")]
fn show_error(document: &web_sys::Document, text: &str) {
    log::error!("{text}");
    if let Ok(div) = document.create_element("div") {
        div.set_id("tawdi-panic");
        div.set_class_name("error");
        div.set_text_content(Some(text));
        if let Some(body) = document.body() {
            let _ = body.append_child(&div);
        }
    }
    if let Some(status) = document.get_element_by_id("tawdi-status") {
        status.set_text_content(Some(&serde_json::json!({ "app": "tawdi", "error": text }).to_string()));
    }
}
