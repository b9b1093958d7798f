/* The regular lockstep cycle of hal.lockstep.FusedLockstep, compiled (hfcosim.hil.session.compiled).
 *
 * A HIL run in lockstep with the host and the emulators in one process makes most cycles
 * "regular" (no event, fault, clipping, heartbeat or state change).  hal.lockstep makes such a
 * cycle in Python on the hal objects; this file makes the same cycle on a copy of their state
 * held here: SYNC, each emulator's frames (the motor drivers' feedback, the F/T sensor's
 * frames), their encoding with the DBC layout and the E2E CRC, the host drivers' decoding and
 * checks, the CAN log lines, then the command frames and the emulators' time step.  Each
 * phase first checks that it is regular, as hal.lockstep does; if not, it returns 0 having
 * changed nothing and the Python side writes the state back to the hal objects and lets the
 * ordinary code make the phase.  Same numbers: the same IEEE operations in the same order
 * (round half to even by nearbyint in the default rounding mode; no contraction into fused
 * multiply-adds: GCC in ISO C mode does not contract, clang is told so below).  tests/test_hil_compiled.py compares whole runs with the Python paths.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF   /* no fused multiply-add (GCC does not contract in ISO C mode) */
#endif
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define HF_MAX_SIG 16
#define HF_MAX_LEN 64
#define HF_MAX_MD 8
#define HF_MAX_FT 4
#define HF_MAX_FTF 3
#define HF_EPS 1e-9

typedef struct {
    int n;               /* signals encoded (the CRC excluded) */
    int length;          /* payload bytes */
    int e2e;             /* last byte is the E2E CRC */
    int byte[HF_MAX_SIG];
    int width[HF_MAX_SIG];   /* bytes of a byte-aligned field, 0: a bit field inside byte[] */
    int is_signed[HF_MAX_SIG];
    int shift[HF_MAX_SIG];
    int bits[HF_MAX_SIG];
    int kind[HF_MAX_SIG];    /* 0 identity, 1 linear */
    int narrow[HF_MAX_SIG];  /* range-checked on decode */
    double scale[HF_MAX_SIG], offset[HF_MAX_SIG];
    double enc_lo[HF_MAX_SIG], enc_hi[HF_MAX_SIG];   /* encode range, the DBC range with its tolerance */
    double dec_lo[HF_MAX_SIG], dec_hi[HF_MAX_SIG];   /* decode range, the DBC range */
} hf_codec;

typedef struct {         /* a host device's reception bookkeeping of one cyclic frame (hal _Track) */
    int modulus;         /* 0: no counter */
    int counter_index;
    int span0, span1;    /* measurement bytes, span1 == 0: none */
    int stuck_cycles;    /* 0: no stuck check */
    int has_counter;     /* last_counter is known */
    int64_t last_counter;
    int has_measure;
    uint8_t measure[HF_MAX_LEN];
    int64_t repeats, last_cycle, received;
} hf_track;

typedef struct {         /* the log line of one frame id and direction */
    char prefix[96];
    char suffix[96];
    int64_t count;
} hf_entry;

typedef struct {
    /* emulator (MotorDriverEmulator) */
    int pos_index, vel_index;          /* into u, -1: the constant */
    double pos_const, vel_const;
    double count;                      /* encoder quantum (rad), 0: none */
    int command_timeout;               /* -1: none */
    double range_lo[3], range_hi[3];
    int fb_modulus, fb_has_bits;
    double tau, emu_lo, emu_hi;
    int mode_expected;
    double heartbeat_hz;
    int64_t next_heartbeat;
    int64_t cycle, last_command_cycle, cmd_cycle, last_cmd_counter;   /* last_cmd_counter -1: None */
    int enabled, limited, warning;
    double target, applied, time, alpha_dt, alpha;
    int64_t rx_frames, tx_frames, commands_received;
    double last_fb[3];
    int fb_id;
    hf_codec fb;
    /* host driver (MotorDriver) */
    int fb_index[8];                   /* position velocity effort counter enabled limited warning fault */
    int fb_fault_bits;                 /* index of FaultBits, -1: none */
    int has_pos_limits, has_vel_limit, sync_mode;
    double pos_lo, pos_hi, vel_limit, eff_lo, eff_hi, eff_margin;
    int64_t timeout_cycles, heartbeat_timeout, last_heartbeat;   /* heartbeat_timeout -1: none */
    double position, velocity, effort;
    int flags[4];
    int64_t counter, sample_cycle, dev_cycle, changes_mark, cmd_changes;
    double command, last_sent, cmd_resolution, drv_lo, drv_hi;
    int has_last_sent, mode;
    int64_t cmd_counter, cmd_modulus;
    int cmd_id;
    hf_codec cmd;
    hf_track track;
    hf_entry fb_entry, cmd_entry;
} hf_md;

typedef struct {
    int src_index[6];                  /* into u, -1: the constant */
    double src_const[6];
    double bias[6], sigma[6], lsb[6], rated[6], lo, hi, counts[6];
    int quantise, has_counts, modulus, n_frames;
    int64_t cycle, rx_frames, tx_frames;
    double time, heartbeat_hz;
    int64_t next_heartbeat;
    double last_wrench[6];
    int frame_id[HF_MAX_FTF], first[HF_MAX_FTF], n_axes[HF_MAX_FTF];
    hf_codec codec[HF_MAX_FTF];
    /* host sensor (FTSensor) */
    int role[HF_MAX_FTF];              /* 0 force, 1 moment, 2 wrench */
    int idx[HF_MAX_FTF][6], i_sat[HF_MAX_FTF], i_warn[HF_MAX_FTF], i_err[HF_MAX_FTF], i_cnt[HF_MAX_FTF];
    int has_per_count, sync_mode;
    double per_count[HF_MAX_FTF][6];
    double force_range, moment_range;
    int64_t timeout_cycles;
    double force[3], moment[3];
    int warn[HF_MAX_FTF];
    int64_t counter, sample_cycle, dev_cycle;
    hf_track track[HF_MAX_FTF];
    hf_entry entry[HF_MAX_FTF];
} hf_ft;

typedef struct {
    int n_md, n_ft;
    hf_md md[HF_MAX_MD];
    hf_ft ft[HF_MAX_FT];
    uint8_t crc_table[256];
    int64_t hw_cycle, frames_sent, frames_received, phases, reads, writes, advances;
    double started;                    /* the log's start time */
    hf_entry sync_entry;
    char *text;                        /* the CAN log lines not yet written */
    int64_t text_len, text_cap, flush_at;
    double *u;                         /* the sampled plant outputs */
    int why;                           /* the check that found the last phase not regular (line) */
} hf_ls;

size_t hf_ls_size(void) { return sizeof(hf_ls); }

/* Offsets of members spread over each struct, in this order (the ctypes mirror is checked
 * against them before the library is used). */
static const size_t hf_offsets[] = {
    offsetof(hf_codec, n), offsetof(hf_codec, width), offsetof(hf_codec, narrow), offsetof(hf_codec, scale),
    offsetof(hf_codec, dec_hi),
    offsetof(hf_track, modulus), offsetof(hf_track, last_counter), offsetof(hf_track, measure),
    offsetof(hf_track, received),
    offsetof(hf_md, pos_const), offsetof(hf_md, command_timeout), offsetof(hf_md, next_heartbeat),
    offsetof(hf_md, last_cmd_counter), offsetof(hf_md, alpha), offsetof(hf_md, last_fb), offsetof(hf_md, fb),
    offsetof(hf_md, fb_index), offsetof(hf_md, eff_margin), offsetof(hf_md, last_heartbeat),
    offsetof(hf_md, flags), offsetof(hf_md, cmd_changes), offsetof(hf_md, drv_hi), offsetof(hf_md, cmd_modulus),
    offsetof(hf_md, cmd), offsetof(hf_md, track), offsetof(hf_md, cmd_entry),
    offsetof(hf_ft, src_const), offsetof(hf_ft, counts), offsetof(hf_ft, n_frames), offsetof(hf_ft, time),
    offsetof(hf_ft, last_wrench), offsetof(hf_ft, codec), offsetof(hf_ft, idx), offsetof(hf_ft, i_cnt),
    offsetof(hf_ft, per_count), offsetof(hf_ft, timeout_cycles), offsetof(hf_ft, warn),
    offsetof(hf_ft, dev_cycle), offsetof(hf_ft, track), offsetof(hf_ft, entry),
    offsetof(hf_ls, md), offsetof(hf_ls, ft), offsetof(hf_ls, crc_table), offsetof(hf_ls, advances),
    offsetof(hf_ls, started), offsetof(hf_ls, text), offsetof(hf_ls, flush_at), offsetof(hf_ls, u),
    offsetof(hf_ls, why),
};
size_t hf_ls_offset(int i) {
    return i >= 0 && i < (int)(sizeof hf_offsets / sizeof hf_offsets[0]) ? hf_offsets[i] : (size_t)-1;
}
size_t hf_md_size(void) { return sizeof(hf_md); }
size_t hf_ft_size(void) { return sizeof(hf_ft); }
size_t hf_codec_size(void) { return sizeof(hf_codec); }

/* ------------------------------------------------------------------ codec */
static int64_t pymod(int64_t a, int64_t m) { int64_t r = a % m; return r < 0 ? r + m : r; }

static int field_range(int width, int is_signed, int64_t raw) {
    if (width == 8) return 1;
    int64_t lo, hi;
    if (is_signed) { hi = ((int64_t)1 << (8 * width - 1)) - 1; lo = -hi - 1; }
    else { lo = 0; hi = ((int64_t)1 << (8 * width)) - 1; }
    return raw >= lo && raw <= hi;
}

static uint8_t crc_of(const hf_ls *s, int can_id, const uint8_t *body, int n) {
    const uint8_t *t = s->crc_table;
    uint8_t crc = t[t[0xFF ^ (can_id & 0xFF)] ^ ((can_id >> 8) & 0xFF)];
    for (int i = 0; i < n; i++) crc = t[crc ^ body[i]];
    return crc ^ 0xFF;
}

/* MessageCodec.encode: 0 when a value is outside its range (HalRangeError there) */
static int encode(const hf_ls *s, const hf_codec *c, int can_id, const double *v, uint8_t *out) {
    memset(out, 0, (size_t)c->length);
    for (int i = 0; i < c->n; i++) {
        double x = v[i];
        if (!(c->enc_lo[i] <= x && x <= c->enc_hi[i])) return 0;
        double r;
        if (c->kind[i] == 0) r = nearbyint(x);
        else if (c->offset[i] == 0.0) r = nearbyint(x / c->scale[i]);
        else r = nearbyint((x - c->offset[i]) / c->scale[i]);
        if (!(r > -9.2e18 && r < 9.2e18)) return 0;
        int64_t raw = (int64_t)r;
        if (c->width[i]) {
            if (!field_range(c->width[i], c->is_signed[i], raw)) return 0;
            uint64_t u = (uint64_t)raw;
            for (int b = 0; b < c->width[i]; b++) out[c->byte[i] + b] = (uint8_t)(u >> (8 * b));
        } else {
            int64_t mask = ((int64_t)1 << c->bits[i]) - 1;
            out[c->byte[i]] |= (uint8_t)((raw & mask) << c->shift[i]);
        }
    }
    if (c->e2e) out[c->length - 1] = crc_of(s, can_id, out, c->length - 1);
    return 1;
}

/* MessageCodec.decode_own of a frame just encoded: 0 when a value is outside its DBC range */
static int decode(const hf_codec *c, const uint8_t *d, double *v) {
    for (int i = 0; i < c->n; i++) {
        int64_t raw;
        if (c->width[i]) {
            uint64_t u = 0;
            for (int b = 0; b < c->width[i]; b++) u |= (uint64_t)d[c->byte[i] + b] << (8 * b);
            if (c->is_signed[i] && c->width[i] < 8) {
                uint64_t sign = (uint64_t)1 << (8 * c->width[i] - 1);
                raw = (int64_t)(u ^ sign) - (int64_t)sign;
            } else raw = (int64_t)u;
        } else {
            int64_t mask = ((int64_t)1 << c->bits[i]) - 1;
            raw = (d[c->byte[i]] >> c->shift[i]) & mask;
            if (c->is_signed[i]) { int64_t sign = (int64_t)1 << (c->bits[i] - 1); raw = (raw ^ sign) - sign; }
        }
        double x = (double)raw;
        if (c->kind[i] == 1) x = c->offset[i] == 0.0 ? x * c->scale[i] : x * c->scale[i] + c->offset[i];
        if (c->narrow[i] && !(c->dec_lo[i] <= x && x <= c->dec_hi[i])) return 0;
        v[i] = x;
    }
    return 1;
}

/* The codec alone (tests compare it with hal.codecs.MessageCodec) */
int hf_codec_encode(const hf_ls *s, const hf_codec *c, int can_id, const double *v, uint8_t *out) {
    return encode(s, c, can_id, v, out);
}
int hf_codec_decode(const hf_codec *c, const uint8_t *d, double *v) { return decode(c, d, v); }

/* ------------------------------------------------------------------ log */
static int reserve(hf_ls *s, int64_t more) { return s->text_len + more <= s->text_cap; }

static void log_line(hf_ls *s, const char *ts, hf_entry *e, const uint8_t *data, int n) {
    static const char hex[] = "0123456789ABCDEF";
    char *p = s->text + s->text_len;
    size_t k = strlen(ts);
    memcpy(p, ts, k); p += k;
    k = strlen(e->prefix); memcpy(p, e->prefix, k); p += k;
    for (int i = 0; i < n; i++) {
        if (i) *p++ = ' ';
        *p++ = hex[data[i] >> 4];
        *p++ = hex[data[i] & 15];
    }
    k = strlen(e->suffix); memcpy(p, e->suffix, k); p += k;
    *p++ = '\n';
    s->text_len = p - s->text;
    e->count++;
}

static void ts_text(const hf_ls *s, double t, char *out) {   /* |t| < 1e15 (checked by the phases) */
    if (t >= s->started) t -= s->started;
    snprintf(out, 48, "% 9.6f ", t);
}

/* ------------------------------------------------------------------ read */
#define FAIL do { s->why = __LINE__; return 0; } while (0)
static double source(const hf_ls *s, int index, double constant) { return index < 0 ? constant : s->u[index]; }

/* FusedLockstep._track: 1 and the new (counter, repeats, measure) of a regular frame; ``suspicious``:
 * the device's _frozen_suspicious() (identical samples would now mean a frozen measurement) */
static int track_check(const hf_track *tr, int sync_mode, int suspicious, const double *values,
                       const uint8_t *data, int64_t cycle, int64_t *counter, int64_t *repeats, int *new_measure) {
    *counter = 0;
    if (tr->modulus) {
        *counter = (int64_t)values[tr->counter_index];
        if (tr->has_counter) {
            if (pymod(*counter - tr->last_counter, tr->modulus) != 1) return 0;
            if (sync_mode && cycle - tr->last_cycle != 1) return 0;
        }
    }
    *repeats = tr->repeats;
    *new_measure = 0;
    if (tr->span1 && tr->stuck_cycles) {
        *new_measure = 1;
        int n = tr->span1 - tr->span0;
        if (tr->has_measure && memcmp(data + tr->span0, tr->measure, (size_t)n) == 0) {
            *repeats += 1;
            if (*repeats + 1 >= tr->stuck_cycles && suspicious) return 0;   /* (a stuck event may be due) */
        } else *repeats = 0;
    }
    return 1;
}

static void track_commit(hf_track *tr, const uint8_t *data, int64_t counter, int64_t repeats, int new_measure,
                         int64_t cycle) {
    if (tr->modulus) { tr->last_counter = counter; tr->has_counter = 1; }
    if (new_measure) {
        tr->repeats = repeats;
        memcpy(tr->measure, data + tr->span0, (size_t)(tr->span1 - tr->span0));
        tr->has_measure = 1;
    }
    tr->last_cycle = cycle;
    tr->received += 1;
}

typedef struct {
    uint8_t data[HF_MAX_LEN];
    double v[HF_MAX_SIG];
    int64_t counter, repeats;
    int new_measure;
} hf_frame;

/* One cycle's SYNC, frames and host read (FusedLockstep.read): 1, or 0 (nothing changed). */
int hf_ls_read(hf_ls *s, double t) {
    int64_t cycle = s->hw_cycle;
    if (!(fabs(t) < 1e15 && fabs(t - s->started) < 1e15)) FAIL;   /* (the log's timestamp text) */
    hf_frame mdf[HF_MAX_MD], ftf[HF_MAX_FT][HF_MAX_FTF];
    double md_vals[HF_MAX_MD][3], ft_vals[HF_MAX_FT][6];
    int64_t need = 256;
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        if (m->command_timeout >= 0 && m->enabled && m->cycle - m->last_command_cycle > m->command_timeout) FAIL;
        double pos = source(s, m->pos_index, m->pos_const), vel = source(s, m->vel_index, m->vel_const);
        if (m->count != 0.0 && isfinite(pos)) pos = nearbyint(pos / m->count) * m->count;
        double eff = m->applied, pve[3] = {pos, vel, eff};
        for (int k = 0; k < 3; k++)
            if (!(isfinite(pve[k]) && m->range_lo[k] <= pve[k] && pve[k] <= m->range_hi[k])) FAIL;
        double v[HF_MAX_SIG] = {pos, vel, eff, (double)pymod(m->cycle, m->fb_modulus), (double)m->enabled,
                                (double)m->limited, (double)m->warning, 0.0, 0.0};
        hf_frame *f = &mdf[i];
        if (!encode(s, &m->fb, m->fb_id, v, f->data)) FAIL;
        if (!decode(&m->fb, f->data, f->v)) FAIL;
        /* FusedLockstep._md_feedback */
        /* MotorDriver._frozen_suspicious: the command changed in enough of the last cycles */
        int64_t needed = m->track.stuck_cycles / 2 > 2 ? m->track.stuck_cycles / 2 : 2;
        int suspicious = m->cmd_changes - m->changes_mark >= needed;
        if (!track_check(&m->track, m->sync_mode, suspicious, f->v, f->data, cycle, &f->counter, &f->repeats,
                         &f->new_measure))
            FAIL;
        const int *ix = m->fb_index;
        double p = f->v[ix[0]], w = f->v[ix[1]], e = f->v[ix[2]];
        if (f->v[ix[7]] != 0.0 || (m->fb_fault_bits >= 0 && f->v[m->fb_fault_bits] != 0.0)) FAIL;
        if (m->has_pos_limits && !(m->pos_lo <= p && p <= m->pos_hi)) FAIL;
        if (m->has_vel_limit && fabs(w) > m->vel_limit) FAIL;
        if (!(m->eff_lo - m->eff_margin <= e && e <= m->eff_hi + m->eff_margin)) FAIL;
        /* FusedLockstep._end_cycle_regular (every track of the device arrives this cycle) */
        if (m->heartbeat_timeout >= 0 && cycle - m->last_heartbeat >= m->heartbeat_timeout) FAIL;
        md_vals[i][0] = pos; md_vals[i][1] = vel; md_vals[i][2] = eff;
        need += 256 + 3 * m->fb.length;
    }
    for (int i = 0; i < s->n_ft; i++) {
        hf_ft *g = &s->ft[i];
        double out[6];
        int saturated = 0;
        for (int k = 0; k < 6; k++) {   /* FTSensorModel.measure_values without noise */
            double x = source(s, g->src_index[k], g->src_const[k]);
            if (!isfinite(x)) FAIL;
            double m = x + g->bias[k] + 0.0 * g->sigma[k];
            if (fabs(m) > g->rated[k]) saturated = 1;
            if (g->quantise) {
                double q = m / g->lsb[k];
                double c = (q - q == 0.0) ? nearbyint(q) : q;
                if (c < g->lo) { c = g->lo; saturated = 1; }
                else if (c > g->hi) { c = g->hi; saturated = 1; }
                out[k] = c * g->lsb[k];
            } else out[k] = m;
        }
        if (saturated) FAIL;
        double sent[6];
        for (int k = 0; k < 6; k++) sent[k] = g->has_counts ? nearbyint(out[k] * g->counts[k]) : out[k];
        double counter = (double)pymod(g->cycle, g->modulus);
        for (int j = 0; j < g->n_frames; j++) {
            double v[HF_MAX_SIG];
            int n = g->n_axes[j];
            for (int k = 0; k < n; k++) v[k] = sent[g->first[j] + k];
            v[n] = counter; v[n + 1] = 0.0; v[n + 2] = 0.0; v[n + 3] = 0.0;
            hf_frame *f = &ftf[i][j];
            if (!encode(s, &g->codec[j], g->frame_id[j], v, f->data)) FAIL;
            if (!decode(&g->codec[j], f->data, f->v)) FAIL;
            /* FusedLockstep._ft_frame */
            if (f->v[g->i_sat[j]] != 0.0 || f->v[g->i_err[j]] != 0.0) FAIL;
            if (!track_check(&g->track[j], g->sync_mode, 1, f->v, f->data, cycle, &f->counter, &f->repeats,
                             &f->new_measure))
                FAIL;
            int na = g->role[j] == 2 ? 6 : 3;
            for (int k = 0; k < na; k++) {
                double x = f->v[g->idx[j][k]];
                if (g->has_per_count) x = x * g->per_count[j][k];
                double limit = g->role[j] == 0 ? g->force_range : g->role[j] == 1 ? g->moment_range
                               : (k < 3 ? g->force_range : g->moment_range);
                if (!(isfinite(x) && fabs(x) <= limit)) FAIL;
            }
            need += 256 + 3 * g->codec[j].length;
        }
        for (int k = 0; k < 6; k++) ft_vals[i][k] = out[k];
    }
    if (!reserve(s, need)) return -1;   /* the caller writes the lines out and calls again */
    /* -- commit */
    char ts[48];
    ts_text(s, t, ts);
    s->frames_sent += 1;
    log_line(s, ts, &s->sync_entry, NULL, 0);
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        hf_frame *f = &mdf[i];
        memcpy(m->last_fb, md_vals[i], sizeof m->last_fb);
        m->rx_frames += 1; m->tx_frames += 1; m->cycle += 1;
        s->frames_received += 1;
        log_line(s, ts, &m->fb_entry, f->data, m->fb.length);
        track_commit(&m->track, f->data, f->counter, f->repeats, f->new_measure, cycle);
        const int *ix = m->fb_index;
        double p = f->v[ix[0]], w = f->v[ix[1]], e = f->v[ix[2]];
        if (p != m->position || w != m->velocity || e != m->effort) m->changes_mark = m->cmd_changes;
        m->position = p; m->velocity = w; m->effort = e;
        m->flags[0] = f->v[ix[4]] != 0.0; m->flags[1] = f->v[ix[5]] != 0.0; m->flags[2] = f->v[ix[6]] != 0.0;
        m->flags[3] = 0;
        m->counter = (int64_t)f->v[ix[3]];
        m->sample_cycle = cycle;
        m->dev_cycle = cycle;
    }
    for (int i = 0; i < s->n_ft; i++) {
        hf_ft *g = &s->ft[i];
        memcpy(g->last_wrench, ft_vals[i], sizeof g->last_wrench);
        g->rx_frames += 1; g->tx_frames += g->n_frames; g->cycle += 1;
        for (int j = 0; j < g->n_frames; j++) {
            hf_frame *f = &ftf[i][j];
            s->frames_received += 1;
            log_line(s, ts, &g->entry[j], f->data, g->codec[j].length);
            track_commit(&g->track[j], f->data, f->counter, f->repeats, f->new_measure, cycle);
            int na = g->role[j] == 2 ? 6 : 3;
            for (int k = 0; k < na; k++) {
                double x = f->v[g->idx[j][k]];
                if (g->has_per_count) x = x * g->per_count[j][k];
                if (g->role[j] == 0) g->force[k] = x;
                else if (g->role[j] == 1) g->moment[k] = x;
                else if (k < 3) g->force[k] = x;
                else g->moment[k - 3] = x;
            }
            g->warn[j] = f->v[g->i_warn[j]] != 0.0;
            g->counter = (int64_t)f->v[g->i_cnt[j]];
            g->sample_cycle = cycle;
        }
        g->dev_cycle = cycle;
    }
    s->hw_cycle = cycle + 1;
    s->phases += 1;
    s->reads += 1;
    return s->text_len >= s->flush_at ? 2 : 1;
}

/* ------------------------------------------------------------------ write */
/* The command frames of commands[i] (driver i, N m or N; NAN: hold the last command) and the
 * emulators taking them (FusedLockstep.write): 1, or 0 (nothing changed). */
int hf_ls_write(hf_ls *s, double t, const double *commands) {
    if (!(fabs(t) < 1e15 && fabs(t - s->started) < 1e15)) FAIL;
    uint8_t data[HF_MAX_MD][HF_MAX_LEN];
    double dec[HF_MAX_MD][HF_MAX_SIG], effort[HF_MAX_MD], target[HF_MAX_MD];
    int64_t need = 0;
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        double x = commands[i];
        if (isnan(x)) x = m->command;
        else if (!(m->drv_lo <= x && x <= m->drv_hi && isfinite(x))) FAIL;
        double v[HF_MAX_SIG] = {x, (double)m->mode, 1.0, 0.0, (double)m->cmd_counter};
        if (!encode(s, &m->cmd, m->cmd_id, v, data[i])) FAIL;
        double *d = dec[i];
        if (!decode(&m->cmd, data[i], d)) FAIL;
        /* setpoint, mode, enable, fault_reset, counter: MotorDriverEmulator._on_command */
        if ((m->cmd_cycle == m->cycle && m->cycle > 0) || d[3] != 0.0 || d[2] == 0.0 || d[1] == 0.0
            || d[1] != (double)m->mode_expected)
            FAIL;
        if (m->last_cmd_counter >= 0 && pymod((int64_t)d[4] - m->last_cmd_counter, 256) != 1) FAIL;
        effort[i] = x;
        /* min(max(setpoint, lo), hi) as Python picks: the first argument unless the other is beyond it */
        double c = m->emu_lo > d[0] ? m->emu_lo : d[0];
        target[i] = m->emu_hi < c ? m->emu_hi : c;
        need += 256 + 3 * m->cmd.length;
    }
    if (!reserve(s, need)) return -1;
    char ts[48];
    ts_text(s, t, ts);
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        double x = effort[i];
        m->command = x;
        if (!m->has_last_sent || fabs(x - m->last_sent) > m->cmd_resolution) {
            m->cmd_changes += 1;
            m->last_sent = x;
            m->has_last_sent = 1;
        }
        m->cmd_counter = pymod(m->cmd_counter + 1, m->cmd_modulus);
        s->frames_sent += 1;
        log_line(s, ts, &m->cmd_entry, data[i], m->cmd.length);
    }
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        double *d = dec[i];
        m->rx_frames += 1;
        m->commands_received += 1;
        m->cmd_cycle = m->cycle;
        m->last_cmd_counter = (int64_t)d[4];
        m->last_command_cycle = m->cycle;
        m->limited = target[i] != d[0];
        m->warning = 0;
        m->enabled = 1;
        m->target = target[i];
    }
    s->phases += 1;
    s->writes += 1;
    return s->text_len >= s->flush_at ? 2 : 1;
}

/* ------------------------------------------------------------------ advance */
/* Every emulator to absolute time t (FusedLockstep.advance): 1, or 0 (a heartbeat is due). */
int hf_ls_advance(hf_ls *s, double t) {
    if (!isfinite(t)) FAIL;
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        if (t < m->time - HF_EPS) FAIL;
        if (m->heartbeat_hz > 0 && (double)m->next_heartbeat / m->heartbeat_hz <= t + HF_EPS) FAIL;
    }
    for (int i = 0; i < s->n_ft; i++) {
        hf_ft *g = &s->ft[i];
        if (t < g->time - HF_EPS) FAIL;
        if (g->heartbeat_hz > 0 && (double)g->next_heartbeat / g->heartbeat_hz <= t + HF_EPS) FAIL;
    }
    for (int i = 0; i < s->n_md; i++) {
        hf_md *m = &s->md[i];
        double dt = t - m->time;
        if (!(dt > 0.0)) dt = 0.0;
        double target = m->enabled ? m->target : 0.0;
        if (m->tau <= 0.0) m->applied = target;
        else {
            if (dt != m->alpha_dt) { m->alpha_dt = dt; m->alpha = 1.0 - exp(-dt / m->tau); }
            m->applied += m->alpha * (target - m->applied);
        }
        m->time = t;
    }
    for (int i = 0; i < s->n_ft; i++) s->ft[i].time = t;
    s->phases += 1;
    s->advances += 1;
    return 1;
}
