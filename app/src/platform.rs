//! The few things that differ between the browser and a native window:
//! the URL hash, the page title and status element, saving and opening
//! files, and gamepads. Everything else is one code path.
//!
//! On the web, files are read and offered for download with `gloo-file`
//! (blobs, object URLs, the file reader) and the picker's event is listened
//! to with `gloo-events`; web-sys is left for what gloo does not wrap (the
//! hash, the title, the status element, the anchor click that starts a
//! download, gamepads).

#[cfg(target_arch = "wasm32")]
pub use web::*;

#[cfg(not(target_arch = "wasm32"))]
pub use native::*;

/// What can go wrong in the platform layer.
#[derive(Debug, thiserror::Error)]
pub enum PlatformError {
    /// Natively: a file could not be written.
    #[error("writing {name}: {source}")]
    Write {
        name: String,
        #[source]
        source: std::io::Error,
    },
    /// On the web: the page has no document to work in.
    #[error("no document")]
    NoDocument,
    /// On the web: the browser refused, with its exception as text.
    #[error("{0}")]
    Browser(String),
    /// A picked or dropped file could not be read.
    #[error("{0}")]
    Read(String),
    /// On the web: a fetch was answered with an HTTP error.
    #[error("the server answered {status} {text}")]
    Http { status: u16, text: String },
    /// A fetched file is larger than asked for (it was not read).
    #[error("it is {size} bytes, more than the {max} bytes accepted")]
    TooLarge { size: usize, max: usize },
    /// Natively: a URL that is no relative path into the site folder.
    #[error("{url:?} is not a path into the site folder {site}")]
    NotOnSite { url: String, site: String },
}

/// A file read asynchronously (picked or dropped): its name and contents.
pub type Received = (String, Result<Vec<u8>, PlatformError>);

/// Files read asynchronously, waiting for the app.
type Inbox = std::rc::Rc<std::cell::RefCell<Vec<Received>>>;

#[cfg(target_arch = "wasm32")]
mod web {
    use eframe::egui;
    use gloo_events::EventListener;
    use gloo_file::{Blob, ObjectUrl};
    use wasm_bindgen::JsCast;

    use super::{PlatformError, Received};

    /// The run's workers: `exactly` this many Web Workers, or one for each
    /// of the browser's cores (`navigator.hardwareConcurrency`), at most
    /// `cap`, one of them sitting out while the scene animates if they take
    /// every core ([`crate::workers::worker_count`]). Each is an instance of this page's own wasm module:
    /// the module compiled for the page is posted to it (not fetched again)
    /// with the URL of wasm-bindgen's glue, which it imports; it answers
    /// with [`crate::workers::Worker::answer_json`] (`tawdi_worker_answer`,
    /// exported by `main.rs`). An error (no module script on the page, a
    /// browser without module workers) is the caller's cue to run in the
    /// frame instead.
    pub fn spawn_workers(exactly: Option<usize>, cap: usize) -> Result<crate::workers::Pool, String> {
        let window = web_sys::window().ok_or("no window")?;
        let cores = window.navigator().hardware_concurrency();
        let cores = (cores.is_finite() && cores >= 1.0).then_some(cores as usize);
        let (n, spare) = crate::workers::worker_count(cores, exactly, cap);
        let document = window.document().ok_or("no document")?;
        let link = document
            .query_selector("link[rel=modulepreload]")
            .map_err(|e| format!("{e:?}"))?
            .ok_or("the page names no module script (<link rel=modulepreload>)")?;
        let href = link.get_attribute("href").ok_or("the module script link has no href")?;
        let base = document.base_uri().ok().flatten().or_else(|| window.location().href().ok()).unwrap_or_default();
        let glue = web_sys::Url::new_with_base(&href, &base).map_err(|e| format!("{e:?}"))?.href();
        let glue = serde_json::to_string(&glue).map_err(|e| e.to_string())?;
        // Messages that arrive before the module is ready wait in `queue`;
        // a failure to start is answered as a text starting with "!".
        let script = format!(
            "let queue = [], answer = null, started = false;\n\
             self.onmessage = async (event) => {{\n\
               if (!started) {{\n\
                 started = true;\n\
                 try {{\n\
                   const glue = await import({glue});\n\
                   await glue.default({{ module_or_path: event.data }});\n\
                   answer = glue.tawdi_worker_answer;\n\
                   for (const m of queue.splice(0)) self.postMessage(answer(m));\n\
                 }} catch (err) {{ self.postMessage('!' + String(err)); }}\n\
                 return;\n\
               }}\n\
               if (answer) self.postMessage(answer(event.data)); else queue.push(event.data);\n\
             }};\n"
        );
        let options = web_sys::BlobPropertyBag::new();
        options.set_type("text/javascript");
        let parts = js_sys::Array::of1(&script.into());
        let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &options).map_err(|e| format!("{e:?}"))?;
        let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(|e| format!("{e:?}"))?;
        let module = wasm_bindgen::module();
        let mut workers: Vec<Box<dyn crate::workers::Transport>> = Vec::new();
        for _ in 0..n {
            workers.push(Box::new(WebWorker::start(&url, &module)?));
        }
        Ok(crate::workers::Pool::new(workers).with_spare(spare))
    }

    type Shared<T> = std::rc::Rc<std::cell::RefCell<T>>;

    /// One Web Worker: its answers and its failure, filled by its events,
    /// and what it was started from (to start it again).
    struct WebWorker {
        url: String,
        module: wasm_bindgen::JsValue,
        worker: web_sys::Worker,
        wake: Shared<Option<std::rc::Rc<dyn Fn()>>>,
        answers: Shared<Vec<String>>,
        failure: Shared<Option<String>>,
        _listeners: [EventListener; 2],
    }

    impl WebWorker {
        fn start(url: &str, module: &wasm_bindgen::JsValue) -> Result<Self, String> {
            let options = web_sys::WorkerOptions::new();
            options.set_type(web_sys::WorkerType::Module);
            let worker = web_sys::Worker::new_with_options(url, &options).map_err(|e| format!("{e:?}"))?;
            let answers: Shared<Vec<String>> = Default::default();
            let failure: Shared<Option<String>> = Default::default();
            let wake: Shared<Option<std::rc::Rc<dyn Fn()>>> = Default::default();
            let (a, f, w) = (answers.clone(), failure.clone(), wake.clone());
            let message = EventListener::new(&worker, "message", move |event| {
                let data = event.dyn_ref::<web_sys::MessageEvent>().and_then(|m| m.data().as_string());
                match data {
                    Some(text) if text.starts_with('!') => *f.borrow_mut() = Some(text[1..].to_string()),
                    Some(text) => a.borrow_mut().push(text),
                    None => *f.borrow_mut() = Some("a message that is no text".to_string()),
                }
                // File the answer now, not at the next frame.
                let wake = w.borrow().clone();
                if let Some(wake) = wake {
                    wake();
                }
            });
            let f = failure.clone();
            let error = EventListener::new(&worker, "error", move |event| {
                let text = event.dyn_ref::<web_sys::ErrorEvent>().map(|e| e.message()).unwrap_or_default();
                *f.borrow_mut() = Some(format!("the worker's script failed: {text}"));
            });
            worker.post_message(module).map_err(|e| format!("{e:?}"))?;
            Ok(Self {
                url: url.to_string(),
                module: module.clone(),
                worker,
                wake,
                answers,
                failure,
                _listeners: [message, error],
            })
        }
    }

    impl crate::workers::Transport for WebWorker {
        fn send(&mut self, text: String) {
            if let Err(e) = self.worker.post_message(&text.into()) {
                *self.failure.borrow_mut() = Some(format!("{e:?}"));
            }
        }

        fn receive(&mut self) -> Vec<String> {
            std::mem::take(&mut *self.answers.borrow_mut())
        }

        fn failure(&self) -> Option<String> {
            self.failure.borrow().clone()
        }

        fn restart(&mut self) {
            self.worker.terminate();
            match Self::start(&self.url, &self.module) {
                Ok(fresh) => {
                    *fresh.wake.borrow_mut() = self.wake.borrow_mut().take();
                    *self = fresh;
                }
                Err(e) => *self.failure.borrow_mut() = Some(format!("starting the worker again: {e}")),
            }
        }

        fn set_wakeup(&mut self, wake: std::rc::Rc<dyn Fn()>) {
            *self.wake.borrow_mut() = Some(wake);
        }
    }

    impl Drop for WebWorker {
        fn drop(&mut self) {
            self.worker.terminate();
        }
    }

    /// Files arrive asynchronously from the browser's file picker.
    pub const HAS_FILE_PICKER: bool = true;

    fn document() -> Option<web_sys::Document> {
        web_sys::window()?.document()
    }

    /// A browser exception as an error.
    fn browser(e: wasm_bindgen::JsValue) -> PlatformError {
        PlatformError::Browser(format!("{e:?}"))
    }

    /// The URL hash, with its leading `#`.
    pub fn read_hash() -> Option<String> {
        web_sys::window()?.location().hash().ok()
    }

    /// Replace the hash without adding a history entry.
    pub fn write_hash(hash: &str) {
        let Some(window) = web_sys::window() else { return };
        if let Ok(history) = window.history() {
            let _ = history.replace_state_with_url(&wasm_bindgen::JsValue::NULL, "", Some(&format!("#{hash}")));
        }
    }

    pub fn set_title(_ctx: &egui::Context, title: &str) {
        if let Some(d) = document() {
            d.set_title(title);
        }
    }

    /// Machine-readable progress for tests: the text of `#tawdi-status`.
    pub fn set_status(json: &str) {
        if let Some(el) = document().and_then(|d| d.get_element_by_id("tawdi-status")) {
            el.set_text_content(Some(json));
        }
    }

    /// Milliseconds since the page started loading.
    pub fn page_time_ms() -> Option<f64> {
        Some(web_sys::window()?.performance()?.now())
    }

    /// Offer `bytes` as a download called `name`.
    pub fn save_file(name: &str, bytes: &[u8], mime: &str) -> Result<String, PlatformError> {
        let document = document().ok_or(PlatformError::NoDocument)?;
        let url = ObjectUrl::from(Blob::new_with_options(bytes, Some(mime)));
        // gloo has no download helper: clicking an anchor with a `download`
        // attribute is how a page offers one, so this element is web-sys.
        let a: web_sys::HtmlAnchorElement = document
            .create_element("a")
            .map_err(browser)?
            .dyn_into()
            .map_err(|_| PlatformError::Browser("no anchor".into()))?;
        a.set_href(&url);
        a.set_download(name);
        a.click();
        // The click has started the download: dropping `url` revokes it.
        Ok(format!("downloaded {name}"))
    }

    /// The browser's file picker; picked files land in an inbox read each frame.
    #[derive(Clone, Default)]
    pub struct FilePicker {
        inbox: super::Inbox,
    }

    impl FilePicker {
        pub fn open(&self, ctx: &egui::Context, accept: &str) {
            let Some(document) = document() else { return };
            let Ok(input) = document.create_element("input").map(|e| e.unchecked_into::<web_sys::HtmlInputElement>())
            else {
                return;
            };
            input.set_type("file");
            input.set_accept(accept);
            let inbox = self.inbox.clone();
            let ctx = ctx.clone();
            let picked = input.clone();
            // The element lives as long as the dialog: the listener stays with it.
            EventListener::once(&input, "change", move |_| {
                let Some(file) = picked.files().map(gloo_file::FileList::from).and_then(|f| f.first().cloned()) else {
                    return;
                };
                let name = file.name();
                wasm_bindgen_futures::spawn_local(async move {
                    let bytes = gloo_file::futures::read_as_bytes(&file).await;
                    let bytes = bytes.map_err(|e| PlatformError::Read(e.to_string()));
                    inbox.borrow_mut().push((name, bytes));
                    ctx.request_repaint();
                });
            })
            .forget();
            input.click();
        }

        pub fn take(&self) -> Vec<Received> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    /// The page's origin (`http://127.0.0.1:8080`), for the same-origin check.
    pub fn origin() -> Option<String> {
        web_sys::window()?.location().origin().ok()
    }

    /// Files fetched from the page's site by URL, read asynchronously into
    /// an inbox read each frame (the `#results=` link).
    #[derive(Clone, Default)]
    pub struct Fetcher {
        inbox: super::Inbox,
    }

    impl Fetcher {
        /// Start fetching `url`; at most `max_bytes` are read.
        pub fn get(&self, ctx: &egui::Context, url: &str, max_bytes: usize) {
            let inbox = self.inbox.clone();
            let ctx = ctx.clone();
            let url = url.to_string();
            wasm_bindgen_futures::spawn_local(async move {
                let bytes = fetch_bytes(&url, max_bytes).await;
                inbox.borrow_mut().push((url, bytes));
                ctx.request_repaint();
            });
        }

        pub fn take(&self) -> Vec<Received> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    /// The browser's `fetch`: the body's bytes, refused before reading when
    /// its `Content-Length` says it is larger than `max_bytes`.
    async fn fetch_bytes(url: &str, max_bytes: usize) -> Result<Vec<u8>, PlatformError> {
        use wasm_bindgen_futures::JsFuture;
        let window = web_sys::window().ok_or(PlatformError::NoDocument)?;
        let response = JsFuture::from(window.fetch_with_str(url)).await.map_err(browser)?;
        let response: web_sys::Response =
            response.dyn_into().map_err(|_| PlatformError::Browser("fetch gave no response".into()))?;
        if !response.ok() {
            return Err(PlatformError::Http { status: response.status(), text: response.status_text() });
        }
        let length = response.headers().get("content-length").ok().flatten().and_then(|v| v.parse::<usize>().ok());
        if let Some(size) = length.filter(|n| *n > max_bytes) {
            return Err(PlatformError::TooLarge { size, max: max_bytes });
        }
        let buffer = JsFuture::from(response.array_buffer().map_err(browser)?).await.map_err(browser)?;
        let bytes = js_sys::Uint8Array::new(&buffer);
        let size = bytes.length() as usize;
        if size > max_bytes {
            return Err(PlatformError::TooLarge { size, max: max_bytes });
        }
        Ok(bytes.to_vec())
    }

    /// Files dropped on the page are read asynchronously into the picker's inbox.
    pub fn read_dropped_files(ctx: &egui::Context, picker: &FilePicker) {
        for file in ctx.input(|i| i.raw.dropped_files.clone()) {
            let inbox = picker.inbox.clone();
            let ctx = ctx.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let name = file.path().display().to_string();
                let bytes = file.bytes_async().await.map_err(PlatformError::Read);
                inbox.borrow_mut().push((name, bytes));
                ctx.request_repaint();
            });
        }
    }

    /// The first connected gamepad's first four axes (standard mapping:
    /// left x, left y, right x, right y; y is down-positive there, flipped here).
    pub fn gamepad_axes() -> Option<[f32; 4]> {
        let pads = web_sys::window()?.navigator().get_gamepads().ok()?;
        for pad in pads.iter() {
            let Ok(pad) = pad.dyn_into::<web_sys::Gamepad>() else { continue };
            if !pad.connected() {
                continue;
            }
            let axes = pad.axes();
            let mut out = [0.0f32; 4];
            for (i, o) in out.iter_mut().enumerate() {
                let v = axes.get(i as u32).as_f64().unwrap_or(0.0) as f32;
                let v = if v.abs() < 0.12 { 0.0 } else { v };
                *o = if i % 2 == 1 { -v } else { v };
            }
            return Some(out);
        }
        None
    }
}

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use eframe::egui;

    use super::{PlatformError, Received};

    /// The run's workers: `exactly` this many threads, or one per core, at
    /// most `cap`, one of them sitting out while the scene animates if they
    /// take every core ([`crate::workers::worker_count`]).
    pub fn spawn_workers(exactly: Option<usize>, cap: usize) -> Result<crate::workers::Pool, String> {
        let cores = std::thread::available_parallelism().ok().map(usize::from);
        let (n, spare) = crate::workers::worker_count(cores, exactly, cap);
        Ok(crate::workers::Pool::threads(n).with_spare(spare))
    }

    /// Natively, files are opened by path (or dropped on the window).
    pub const HAS_FILE_PICKER: bool = false;

    pub fn read_hash() -> Option<String> {
        None
    }

    pub fn write_hash(_hash: &str) {}

    pub fn set_title(ctx: &egui::Context, title: &str) {
        ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.to_string()));
    }

    pub fn set_status(_json: &str) {}

    pub fn page_time_ms() -> Option<f64> {
        None
    }

    /// Write `bytes` to `name` in the current directory.
    pub fn save_file(name: &str, bytes: &[u8], _mime: &str) -> Result<String, PlatformError> {
        std::fs::write(name, bytes).map_err(|source| PlatformError::Write { name: name.to_string(), source })?;
        let path = std::env::current_dir().map(|d| d.join(name)).unwrap_or_else(|_| name.into());
        Ok(format!("saved {}", path.display()))
    }

    /// Holds the files dropped on the window until the app reads them.
    #[derive(Clone, Default)]
    pub struct FilePicker {
        inbox: super::Inbox,
    }

    impl FilePicker {
        pub fn open(&self, _ctx: &egui::Context, _accept: &str) {}

        pub fn take(&self) -> Vec<Received> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    /// Natively there is no page, hence no origin.
    pub fn origin() -> Option<String> {
        None
    }

    /// The folder that natively stands for the page's site: `TAWDI_SITE`,
    /// else the `docs/` folder of the source tree the app was built from
    /// (the page's bundle has the committed reproductions at the same
    /// relative paths, `results/<name>/results.json`).
    pub fn site_dir() -> std::path::PathBuf {
        std::env::var_os("TAWDI_SITE")
            .map(Into::into)
            .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../docs").into())
    }

    /// Natively, a URL is a relative path into [`site_dir`], read at once
    /// into the inbox (the app takes it at the next frame, as on the web).
    #[derive(Clone, Default)]
    pub struct Fetcher {
        inbox: super::Inbox,
    }

    impl Fetcher {
        /// Read `url` below the site folder; at most `max_bytes` are read.
        pub fn get(&self, _ctx: &egui::Context, url: &str, max_bytes: usize) {
            let bytes = read_site_file(&site_dir(), url, max_bytes);
            self.inbox.borrow_mut().push((url.to_string(), bytes));
        }

        pub fn take(&self) -> Vec<Received> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    /// `url` (a relative path, `./` or `/` in front and a `?query` or
    /// `#fragment` after it ignored) below `site`: refused when it would
    /// leave the folder (`..`), and before reading when the file is larger
    /// than `max_bytes`.
    pub(super) fn read_site_file(
        site: &std::path::Path,
        url: &str,
        max_bytes: usize,
    ) -> Result<Vec<u8>, PlatformError> {
        use std::io::Read;
        use std::path::{Component, Path};
        let off_site = || PlatformError::NotOnSite { url: url.to_string(), site: site.display().to_string() };
        let rel = url.split(['?', '#']).next().unwrap_or_default();
        let rel = rel.trim_start_matches("./").trim_start_matches('/');
        if rel.is_empty() || Path::new(rel).components().any(|c| !matches!(c, Component::Normal(_))) {
            return Err(off_site());
        }
        let path = site.join(rel);
        let read_error = |e: std::io::Error| PlatformError::Read(format!("{}: {e}", path.display()));
        let file = std::fs::File::open(&path).map_err(read_error)?;
        let metadata = file.metadata().map_err(read_error)?;
        if !metadata.is_file() {
            return Err(PlatformError::Read(format!("{}: not a file", path.display())));
        }
        let size = metadata.len();
        if size > max_bytes as u64 {
            return Err(PlatformError::TooLarge { size: size as usize, max: max_bytes });
        }
        let mut bytes = Vec::new();
        file.take((max_bytes as u64).saturating_add(1)).read_to_end(&mut bytes).map_err(read_error)?;
        if bytes.len() > max_bytes {
            return Err(PlatformError::TooLarge { size: bytes.len(), max: max_bytes });
        }
        Ok(bytes)
    }

    pub fn read_dropped_files(ctx: &egui::Context, picker: &FilePicker) {
        for file in ctx.input(|i| i.raw.dropped_files.clone()) {
            let bytes = file.bytes().map_err(PlatformError::Read);
            picker.inbox.borrow_mut().push((file.path().display().to_string(), bytes));
        }
    }

    /// Gamepads natively (gilrs) are not wired up; the keyboard works.
    pub fn gamepad_axes() -> Option<[f32; 4]> {
        None
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;

    #[test]
    fn a_failed_save_is_a_write_error_that_names_the_file() {
        let name = "no-such-directory-for-tawdi/x.jsonl";
        let err = save_file(name, b"{}", "application/jsonl").unwrap_err();
        assert!(matches!(err, PlatformError::Write { .. }), "{err:?}");
        assert!(err.to_string().starts_with(&format!("writing {name}: ")), "{err}");
        assert!(std::error::Error::source(&err).is_some());
    }

    #[test]
    fn the_native_picker_holds_nothing_until_a_drop() {
        let picker = FilePicker::default();
        picker.open(&eframe::egui::Context::default(), ".jsonl");
        assert!(picker.take().is_empty());
    }

    #[test]
    fn natively_a_url_is_a_bounded_read_below_the_site_folder_and_never_outside_it() {
        let site = std::env::temp_dir().join(format!("tawdi-site-{}", std::process::id()));
        std::fs::create_dir_all(site.join("results/r")).unwrap();
        std::fs::write(site.join("results/r/results.json"), b"{}").unwrap();
        std::fs::write(site.join("big.json"), vec![b' '; 100]).unwrap();
        for url in ["results/r/results.json", "./results/r/results.json", "/results/r/results.json?x=1#y"] {
            assert_eq!(native::read_site_file(&site, url, 10).unwrap(), b"{}", "{url}");
        }
        for url in ["", "../secret.json", "results/../../x", "results/r/"] {
            let err = native::read_site_file(&site, url, 10).unwrap_err();
            let off = matches!(err, PlatformError::NotOnSite { .. }) || matches!(err, PlatformError::Read(_));
            assert!(off, "{url}: {err:?}");
        }
        let err = native::read_site_file(&site, "../x", 10).unwrap_err();
        assert!(err.to_string().contains("is not a path into the site folder"), "{err}");
        let err = native::read_site_file(&site, "missing.json", 10).unwrap_err();
        assert!(err.to_string().contains("missing.json"), "{err}");
        let err = native::read_site_file(&site, "big.json", 99).unwrap_err();
        assert!(matches!(err, PlatformError::TooLarge { size: 100, max: 99 }), "{err:?}");
        std::fs::remove_dir_all(&site).unwrap();
    }

    #[test]
    fn natively_the_committed_examples_are_found_where_the_page_has_them() {
        for example in crate::examples::EXAMPLES {
            let bytes = native::read_site_file(&site_dir(), &example.url(), usize::MAX).unwrap();
            assert_eq!(bytes, example.committed_json().as_bytes(), "{}", example.name);
        }
    }
}
