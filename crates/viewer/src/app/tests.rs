use super::*;

#[test]
fn player_advances_loops_and_stops() {
    let mut p = Player {
        playing: true,
        fps: 10.0,
        ..Player::default()
    };
    assert!(!p.advance(0.05, 5));
    assert!(p.advance(0.05, 5));
    assert_eq!(p.frame, 1);
    assert!(p.advance(0.35, 5));
    assert_eq!(p.frame, 4);
    assert!(p.advance(0.1, 5));
    assert_eq!(p.frame, 0, "loops");
    p.looping = false;
    p.frame = 3;
    p.advance(1.0, 5);
    assert_eq!(p.frame, 4);
    assert!(!p.playing, "stops at the end");
    p.playing = true;
    assert!(!p.advance(0.1, 0));
    assert_eq!(p.frame, 0);
    let mut paused = Player::default();
    assert!(!paused.advance(10.0, 5));
    assert_eq!(paused.frame, 0);
}

#[test]
fn load_errors_become_messages_not_panics() {
    let mut app = ViewerApp::new("test");
    let inbox = app.inbox();
    inbox.lock().unwrap().push(Incoming {
        name: "broken.json".into(),
        text: Ok("{".into()),
    });
    inbox.lock().unwrap().push(Incoming {
        name: "gone.json".into(),
        text: Err("no such file".into()),
    });
    app.drain_inbox();
    assert_eq!(app.layers().len(), 1);
    assert_eq!(app.messages().len(), 2);
    assert!(app.messages()[0].starts_with("broken.json: "));
    assert!(app.messages()[1].contains("gone.json: no such file"));
}

#[test]
fn layers_get_distinct_colours_and_task_truth_follows() {
    let mut app = ViewerApp::new("test");
    let hand = nominal_hand();
    app.add_model("second", hand.clone());
    assert_ne!(app.layers()[0].colour, app.layers()[1].colour);
    let q1: Vec<f64> = hand.joints().map(|j| j.mid_range()).collect();
    let q0 = vec![0.0; hand.dof()];
    let poses = |q: &[f64]| handsynth_kinematics::fk_all(&hand, q);
    let (p0, p1) = (poses(&q0), poses(&q1));
    let mut task = Task::from_poses(
        hand.branches.iter().map(|b| b.name.clone()).collect(),
        (0..5).map(|k| vec![p0[k], p1[k]]).collect(),
    );
    task.truth = Some(handsynth_kinematics::Truth {
        model: hand.clone(),
        angles: vec![q0.clone(), q1.clone()],
    });
    app.set_task("t.json", task);
    assert_eq!(app.layers().len(), 3);
    assert!(app.layers()[2].follow_task);
    assert_eq!(app.layers()[2].q, q0);
    app.player.frame = 1;
    app.apply_task_angles();
    assert_eq!(app.layers()[2].q, q1);
    assert_eq!(app.layers()[0].q, q0, "other layers keep their angles");
}
