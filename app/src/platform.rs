//! The few things that differ between the browser and a native window:
//! the URL hash, the page title and status element, saving and opening
//! files, and gamepads. Everything else is one code path.

#[cfg(target_arch = "wasm32")]
pub use web::*;

#[cfg(not(target_arch = "wasm32"))]
pub use native::*;

/// Files read asynchronously (picked or dropped), waiting for the app.
type Inbox = std::rc::Rc<std::cell::RefCell<Vec<(String, Result<Vec<u8>, String>)>>>;

#[cfg(target_arch = "wasm32")]
mod web {
    use eframe::egui;
    use wasm_bindgen::JsCast;
    use wasm_bindgen::prelude::Closure;

    /// Files arrive asynchronously from the browser's file picker.
    pub const HAS_FILE_PICKER: bool = true;

    fn document() -> Option<web_sys::Document> {
        web_sys::window()?.document()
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
    pub fn save_file(name: &str, bytes: &[u8], mime: &str) -> Result<String, String> {
        let err = |e: wasm_bindgen::JsValue| format!("{e:?}");
        let document = document().ok_or("no document")?;
        let array = js_sys::Uint8Array::from(bytes);
        let parts = js_sys::Array::of1(&array);
        let options = web_sys::BlobPropertyBag::new();
        options.set_type(mime);
        let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&parts, &options).map_err(err)?;
        let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(err)?;
        let a: web_sys::HtmlAnchorElement =
            document.create_element("a").map_err(err)?.dyn_into().map_err(|_| "no anchor")?;
        a.set_href(&url);
        a.set_download(name);
        a.click();
        let _ = web_sys::Url::revoke_object_url(&url);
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
            let on_change = Closure::<dyn FnMut()>::new(move || {
                let Some(file) = picked.files().and_then(|f| f.get(0)) else { return };
                let name = file.name();
                let inbox = inbox.clone();
                let ctx = ctx.clone();
                wasm_bindgen_futures::spawn_local(async move {
                    let bytes = wasm_bindgen_futures::JsFuture::from(file.array_buffer()).await;
                    let bytes = bytes.map(|b| js_sys::Uint8Array::new(&b).to_vec()).map_err(|e| format!("{e:?}"));
                    inbox.borrow_mut().push((name, bytes));
                    ctx.request_repaint();
                });
            });
            input.set_onchange(Some(on_change.as_ref().unchecked_ref()));
            on_change.forget();
            input.click();
        }

        pub fn take(&self) -> Vec<(String, Result<Vec<u8>, String>)> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    /// Files dropped on the page are read asynchronously into the picker's inbox.
    pub fn read_dropped_files(ctx: &egui::Context, picker: &FilePicker) {
        for file in ctx.input(|i| i.raw.dropped_files.clone()) {
            let inbox = picker.inbox.clone();
            let ctx = ctx.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let name = file.path().display().to_string();
                let bytes = file.bytes_async().await;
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
    pub fn save_file(name: &str, bytes: &[u8], _mime: &str) -> Result<String, String> {
        std::fs::write(name, bytes).map_err(|e| format!("writing {name}: {e}"))?;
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

        pub fn take(&self) -> Vec<(String, Result<Vec<u8>, String>)> {
            std::mem::take(&mut *self.inbox.borrow_mut())
        }
    }

    pub fn read_dropped_files(ctx: &egui::Context, picker: &FilePicker) {
        for file in ctx.input(|i| i.raw.dropped_files.clone()) {
            picker.inbox.borrow_mut().push((file.path().display().to_string(), file.bytes()));
        }
    }

    /// Gamepads natively (gilrs) are not wired up; the keyboard works.
    pub fn gamepad_axes() -> Option<[f32; 4]> {
        None
    }
}
