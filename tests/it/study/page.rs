//! The rating page in headless Chromium against the real server: a whole
//! session as a participant — code, plays, answers, a reload mid-way, the
//! resume — and the database then holds exactly the answers given.

use super::fresh_study;
use crate::common::{facepem, path_str, stderr};
use crate::edit::page::{Server, browser, eval};
use facepem::study::export::Study;
use headless_chrome::Tab;
use std::time::{Duration, Instant};

fn wait_for(tab: &Tab, js: &str, what: &str) {
    let t = Instant::now();
    while eval(tab, js) != serde_json::Value::Bool(true) {
        let msg = eval(tab, "document.getElementById('msg').textContent");
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "waiting for {what}: {msg}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn clip_number(tab: &Tab) -> String {
    eval(tab, "document.getElementById('progress').textContent")
        .as_str()
        .unwrap()
        .to_string()
}

/// Plays the clip on screen, answers it, waits for the next.
fn answer(tab: &Tab, emotion: &str, x: u8) {
    let shown = clip_number(tab);
    wait_for(
        tab,
        "!document.getElementById('play').disabled",
        "the play button",
    );
    eval(tab, "document.getElementById('play').click()");
    wait_for(
        tab,
        "document.getElementById('plays-left').textContent.startsWith('2 of 3')",
        "the play counted",
    );
    eval(
        tab,
        &format!("document.querySelector('input[name=emotion][value={emotion}]').click()"),
    );
    eval(
        tab,
        &format!("document.querySelector('input[name=expr][value=\"{x}\"]').click()"),
    );
    wait_for(
        tab,
        "!document.getElementById('submit').disabled",
        "the end of the play",
    );
    eval(tab, "document.getElementById('submit').click()");
    wait_for(
        tab,
        &format!(
            "document.getElementById('progress').textContent !== '{shown}' || !document.getElementById('done').hidden"
        ),
        "the next clip",
    );
}

#[test]
fn a_participant_answers_reloads_resumes_and_the_database_holds_their_answers_unless_chromium_is_missing()
 {
    let Some(browser) = browser() else { return };
    let (_keep, dir) = fresh_study();
    let study = Study::load(&dir).unwrap();
    let me = &study.participants[4];
    let server = Server::start(&["study", "serve", path_str(&dir), "--addr", "127.0.0.1:0"]);
    let tab = browser.new_tab().unwrap();
    tab.navigate_to(&server.url)
        .unwrap()
        .wait_until_navigated()
        .unwrap();

    eval(
        &tab,
        "document.getElementById('code').value = 'WRONG1'; document.getElementById('start').click()",
    );
    wait_for(
        &tab,
        "document.getElementById('msg').textContent === 'unknown participant code'",
        "the refusal",
    );
    eval(
        &tab,
        &format!(
            "document.getElementById('code').value = '{}'; document.getElementById('start').click()",
            me.code.to_lowercase()
        ),
    );
    wait_for(
        &tab,
        "!document.getElementById('trial').hidden",
        "the first clip",
    );
    let n = me.order.len();
    assert_eq!(clip_number(&tab), format!("Clip 1 of {n}"));
    let drawn = eval(&tab, "face.coverage ? face.coverage() : 1");
    assert!(
        drawn.as_f64().unwrap_or(0.0) > 0.0,
        "the face is drawn: {drawn}"
    );

    let shot = |name: &str| {
        let png = tab
            .capture_screenshot(
                headless_chrome::protocol::cdp::Page::CaptureScreenshotFormatOption::Png,
                None,
                None,
                true,
            )
            .unwrap();
        std::fs::write(std::env::temp_dir().join(name), png).unwrap();
    };
    shot("facepem-study-trial.png");
    let given = [
        ("happy", 7),
        ("na", 2),
        ("sad", 9),
        ("angry", 4),
        ("happy", 10),
        ("sad", 1),
    ];
    for &(e, x) in &given[..3] {
        answer(&tab, e, x);
    }
    // A reload mid-way resumes at the first clip not answered, and a play
    // of that clip before the reload still counts.
    eval(&tab, "document.getElementById('play').click()");
    wait_for(
        &tab,
        "document.getElementById('plays-left').textContent.startsWith('2 of 3')",
        "a play before the reload",
    );
    tab.reload(false, None)
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    wait_for(
        &tab,
        "!document.getElementById('trial').hidden",
        "the resumed session",
    );
    assert_eq!(clip_number(&tab), format!("Clip 4 of {n}"));
    wait_for(
        &tab,
        "document.getElementById('plays-left').textContent.startsWith('2 of 3')",
        "the play remembered",
    );
    // Two more plays use up the clip's three.
    for left in ["1 of 3", "0 of 3"] {
        wait_for(
            &tab,
            "!document.getElementById('play').disabled",
            "the play button",
        );
        eval(&tab, "document.getElementById('play').click()");
        wait_for(
            &tab,
            &format!("document.getElementById('plays-left').textContent.startsWith('{left}')"),
            left,
        );
    }
    wait_for(
        &tab,
        "document.getElementById('play').disabled",
        "no fourth play",
    );
    let (e, x) = given[3];
    eval(
        &tab,
        &format!("document.querySelector('input[name=emotion][value={e}]').click()"),
    );
    eval(
        &tab,
        &format!("document.querySelector('input[name=expr][value=\"{x}\"]').click()"),
    );
    wait_for(
        &tab,
        "!document.getElementById('submit').disabled",
        "the answer",
    );
    eval(&tab, "document.getElementById('submit').click()");
    wait_for(
        &tab,
        &format!("document.getElementById('progress').textContent === 'Clip 5 of {n}'"),
        "clip 5",
    );
    for &(e, x) in &given[4..] {
        answer(&tab, e, x);
    }
    wait_for(&tab, "!document.getElementById('done').hidden", "the end");
    shot("facepem-study-done.png");
    server.stop();

    let out = dir.join("ratings.csv");
    let o = facepem(&[
        "study",
        "export-ratings",
        path_str(&dir),
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ratings = facepem::study::read_ratings(&out).unwrap();
    assert_eq!(ratings.len(), n, "exactly the answers given");
    for (i, clip) in me.order.iter().enumerate() {
        let r = ratings.iter().find(|r| r.clip == *clip).unwrap();
        assert_eq!(r.participant, me.code);
        assert_eq!(
            (r.emotion.name(), r.expressiveness),
            given[i],
            "clip {}",
            i + 1
        );
    }
    let answers = facepem::study::responses::Responses::open_existing(&dir, &study)
        .unwrap()
        .answers()
        .unwrap();
    assert_eq!(
        answers
            .iter()
            .find(|a| a.clip == me.order[3])
            .unwrap()
            .plays,
        3
    );
    assert!(answers.iter().all(|a| a.response_ms > 0), "{answers:?}");
}
