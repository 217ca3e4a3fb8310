//! What the cycle publishes: state every cycle, events as they happen, diagnostics at a
//! low rate. All real-time safe: payloads are built on the stack.

use super::ControlLoop;
use super::{Bus, Tick};
use crate::plant::Plant;
use armd_ipc_types::{flag, ControllerCode, Diagnostics, Event, State, PROTOCOL_VERSION};

impl<P: Plant> ControlLoop<P> {
    pub(super) fn publish(&mut self, bus: &mut impl Bus, tick: &Tick) {
        let state = self.state(tick);
        let mut sent = bus.publish_state(&state);
        self.publish_events(bus);
        if self.seq.is_multiple_of(self.diag_every) {
            sent &= bus.publish_diagnostics(&self.diagnostics(tick.deadline_ns));
        }
        self.ipc.publish_failed += u64::from(!sent);
    }

    pub(super) fn publish_events(&mut self, bus: &mut impl Bus) {
        while let Some(e) = self.sup.events.pop() {
            self.event_seq += 1;
            let sent = bus.publish_event(&Event {
                seq: self.event_seq,
                t_ns: e.t_ns,
                kind: e.kind.code(),
                mode: e.mode.code(),
                faults: e.faults,
                detail: e.detail,
            });
            self.ipc.publish_failed += u64::from(!sent);
        }
    }

    pub(super) fn state(&self, tick: &Tick) -> State {
        let mut flags = self.at_limit << flag::AT_LIMIT_SHIFT;
        for (i, &s) in self.out.saturated.iter().enumerate() {
            if s {
                flags |= 1 << (flag::SATURATED_SHIFT + i as u32);
            }
        }
        if self.sup.holder().is_some() {
            flags |= flag::CONTROL_HELD;
        }
        if tick.missed > 0 {
            flags |= flag::OVERRAN;
        }
        if self.off_grid {
            flags |= flag::SAMPLE_OFF_GRID;
        }
        if !self.plant.link_up() {
            flags |= flag::LINK_DOWN;
        }
        let traj = self.sup.traj_status();
        State {
            seq: self.seq,
            t_ns: tick.deadline_ns,
            q: self.q.into(),
            qd: self.qd.into(),
            q_des: self.des.q.into(),
            qd_des: self.des.qd.into(),
            qdd_des: self.des.qdd.into(),
            tau: self.out.tau.into(),
            tip_in: self.kin.fk(&self.q).into(),
            tip_des_in: self.kin.fk(&self.des.q).into(),
            wake_latency_ns: tick.latency_ns,
            cycle_ns: self.last_cycle_ns,
            overruns: self.overruns,
            setpoints_rejected: self.sup.counters.setpoints_rejected_total(),
            protocol_version: PROTOCOL_VERSION,
            mode: self.sup.mode().code(),
            controller: ControllerCode::from(self.core.kind()).code(),
            faults: self.sup.faults(),
            flags,
            cycle_cpu_ns: self.last_cycle_cpu_ns.min(u64::from(u32::MAX)) as u32,
            traj_seq: traj.seq,
            traj_rejected: self.sup.traj_counters().rejected_total(),
            traj_buffered: traj.buffered,
            traj_capacity: traj.capacity,
        }
    }

    fn diagnostics(&self, t_ns: u64) -> Diagnostics {
        let c = &self.sup.counters;
        let t = self.sup.traj_counters();
        Diagnostics {
            t_ns,
            cycles: self.seq + 1,
            overruns: self.overruns,
            setpoints_accepted: c.setpoints_accepted,
            setpoints_rejected: c.setpoints_rejected,
            setpoint_timeouts: c.setpoint_timeouts,
            commands_ok: self.commands.ok,
            commands_refused: self.commands.refused,
            events_dropped: self.sup.events.dropped,
            latency_hist: self.latency.bins,
            cycle_hist: self.cycle_time.bins,
            latency_max_ns: self.latency.max_ns,
            cycle_max_ns: self.cycle_time.max_ns,
            link: self.plant.link_counters(),
            cycle_cpu_hist: self.cycle_cpu.bins,
            cycle_cpu_max_ns: self.cycle_cpu.max_ns,
            points_accepted: t.accepted,
            points_rejected: t.rejected,
            points_lost: t.lost,
            traj_underruns: t.underruns,
            traj_completed: t.completed,
            setpoint_queue_full: self.ipc.setpoint_queue_full,
            publish_failed: self.ipc.publish_failed,
            link_detail: self.plant.link_detail(),
        }
    }
}
